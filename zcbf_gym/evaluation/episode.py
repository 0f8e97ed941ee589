"""Run one episode with any policy (filtered or not) and record everything per step."""

from __future__ import annotations

import time as _time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from zcbf_gym.policies import Policy


@dataclass(frozen=True, eq=False)
class EpisodeRecord:
    """Per-step arrays of one episode (``n`` steps) and the frames rendered on the way.

    ``poses`` and ``obstacle_positions`` (``(n + 1, m, 2)``, ground truth) have ``n + 1``
    rows (the start included); ``start_outlines`` are the obstacles at the start; inputs
    are physical ``(v [m/s], w [rad/s])``; times are seconds. Filter columns are empty
    strings / NaN when the env carries no :class:`~zcbf_gym.wrappers.SafetyFilterWrapper`.
    """

    scenario: str
    seed: int | None
    times: np.ndarray
    poses: np.ndarray
    u_nominal: np.ndarray
    u_executed: np.ndarray
    modes: np.ndarray
    statuses: np.ndarray
    policy_times: np.ndarray
    filter_solve_times: np.ndarray
    filter_step_times: np.ndarray
    min_clearance: np.ndarray
    h_min: np.ndarray
    intervened: np.ndarray
    obstacle_positions: np.ndarray
    obstacle_moving: np.ndarray
    start_outlines: list[np.ndarray]
    goals: np.ndarray
    goal_times: tuple[float, ...]
    num_goals: int
    collisions: int
    total_return: float
    success: bool
    terminated: bool
    truncated: bool
    frames: list[np.ndarray] = field(default_factory=list, repr=False)

    def summary(self) -> dict[str, Any]:
        """JSON-ready figures of the episode."""
        modes, counts = np.unique(self.modes, return_counts=True)
        return {
            "scenario": self.scenario,
            "seed": self.seed,
            "steps": len(self.times),
            "time": float(self.times[-1]) if len(self.times) else 0.0,
            "goals_reached": len(self.goal_times),
            "num_goals": self.num_goals,
            "goal_times": list(self.goal_times),
            "success": self.success,
            "collisions": self.collisions,
            "min_clearance": float(np.min(self.min_clearance)),
            "return": self.total_return,
            "interventions": int(np.sum(self.intervened)),
            "mode_steps": {str(m): int(c) for m, c in zip(modes, counts, strict=True) if m},
            "filter_solve_time": _stats(self.filter_solve_times),
            "filter_step_time": _stats(self.filter_step_times),
            "policy_time": _stats(self.policy_times),
            "terminated": self.terminated,
            "truncated": self.truncated,
        }


def _stats(values: np.ndarray) -> dict[str, float] | None:
    values = values[np.isfinite(values)]
    if not len(values):
        return None
    return {
        "mean": float(np.mean(values)),
        "median": float(np.median(values)),
        "p95": float(np.percentile(values, 95)),
        "max": float(np.max(values)),
    }


def run_episode(
    env: gym.Env,
    policy: Policy,
    *,
    seed: int | None = None,
    frame_every: int = 0,
    progress: bool = False,
) -> EpisodeRecord:
    """Run ``policy`` in ``env`` until the episode ends (give ``env`` a ``TimeLimit``).

    Args:
        env: a zcbf_gym navigation env, optionally wrapped by ``SafetyFilterWrapper``.
        policy: anything with ``predict(observation) -> (action, state)``.
        seed: reset seed.
        frame_every: render a frame every this many steps (0: none; needs a render mode).
        progress: show a tqdm progress bar over the time limit.
    """
    observation, info = env.reset(seed=seed)
    base = env.unwrapped
    robot = base.robot
    rows: list[dict[str, Any]] = []
    poses = [base.odometry_pose]
    truth = base.ground_truth()
    obstacle_positions = [truth["obstacle_positions"]]
    frames = [env.render()] if frame_every else []
    goal_times: list[float] = []
    total_return, terminated, truncated, state = 0.0, False, False, None
    bar = _progress_bar(env, progress)
    while not (terminated or truncated):
        start = _time.perf_counter()
        action, state = policy.predict(observation, state=state)
        policy_time = _time.perf_counter() - start
        goal_index = int(info["goal_index"])
        observation, reward, terminated, truncated, info = env.step(action)
        total_return += float(reward)
        poses.append(base.odometry_pose)
        obstacle_positions.append(base.ground_truth()["obstacle_positions"])
        if int(info["goal_index"]) > goal_index or info["is_success"]:
            goal_times.append(float(info["time"]))
        rows.append(_step_row(env, robot, action, info, policy_time))
        if frame_every and (len(rows) % frame_every == 0 or terminated or truncated):
            frames.append(env.render())
        if bar is not None:
            bar.update(1)
    if bar is not None:
        # An episode that ends before the time limit ends the bar at 100 %, not at 481/3000.
        bar.total = bar.n
        bar.close()
    column = _columns(rows)
    return EpisodeRecord(
        scenario=base.scenario.name,
        seed=seed,
        times=column("time"),
        poses=np.asarray(poses),
        u_nominal=column("u_nominal").reshape(-1, 2),
        u_executed=column("u_executed").reshape(-1, 2),
        modes=column("mode", str),
        statuses=column("status", str),
        policy_times=column("policy_time"),
        filter_solve_times=column("solve_time"),
        filter_step_times=column("step_time"),
        min_clearance=column("min_clearance"),
        h_min=column("h_min"),
        intervened=column("intervened", bool),
        obstacle_positions=np.asarray(obstacle_positions).reshape(len(poses), -1, 2),
        obstacle_moving=truth["obstacle_is_moving"],
        start_outlines=truth["obstacle_outlines"],
        goals=np.asarray(base.goals),
        goal_times=tuple(goal_times),
        num_goals=len(base.goals),
        collisions=int(sum(row["collision"] for row in rows)),
        total_return=total_return,
        success=bool(info["is_success"]),
        terminated=bool(terminated),
        truncated=bool(truncated),
        frames=frames,
    )


def _step_row(
    env: gym.Env, robot: Any, action: np.ndarray, info: dict[str, Any], policy_time: float
) -> dict[str, Any]:
    filtered = "filter_action_safe" in info
    executed = info["filter_action_safe"] if filtered else action
    diagnostics = env.get_wrapper_attr("last_diagnostics") if filtered else None
    return {
        "time": float(info["time"]),
        "u_nominal": robot.action_to_input(np.asarray(action, dtype=np.float64)),
        "u_executed": robot.action_to_input(np.asarray(executed, dtype=np.float64)),
        "mode": info.get("filter_mode", ""),
        "status": info.get("filter_status", ""),
        "policy_time": policy_time,
        "solve_time": float(info.get("filter_solve_time", np.nan)),
        "step_time": diagnostics.total_time if diagnostics is not None else np.nan,
        "min_clearance": float(info["min_clearance"]),
        "h_min": float(info.get("filter_h_min", np.nan)),
        "intervened": bool(info.get("filter_intervened", False)),
        "collision": bool(info["collision"]),
    }


def _columns(rows: list[dict[str, Any]]) -> Callable[..., np.ndarray]:
    def column(key: str, dtype: type = float) -> np.ndarray:
        return np.array([row[key] for row in rows], dtype=dtype)

    return column


def _progress_bar(env: gym.Env, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm.auto import tqdm

    limit = env.spec.max_episode_steps if env.spec is not None else None
    return tqdm(total=limit, unit="step", desc=env.unwrapped.scenario.name or "episode")
