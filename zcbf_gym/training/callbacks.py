"""Safety metrics of a training run: collisions by kind, interventions, throughput.

SB3 already logs the episode return (``rollout/ep_rew_mean``, from ``Monitor``), the
success rate (``rollout/success_rate``, from ``info["is_success"]`` at episode ends) and
the overall throughput (``time/fps``, which includes the gradient updates).
:class:`SafetyMetricsCallback` adds what constrained RL needs: the cumulative cost (the
number of collisions during training) split by what was hit, the filter's intervention
rate, and the env throughput of rollout collection alone.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback


@dataclass
class TrainingCounters:
    """Running totals of a training run (summed over all envs).

    Attributes:
        steps: env steps seen.
        episodes: finished episodes (terminated or truncated).
        successes: episodes that reached all goals without a collision.
        collisions: collision steps = the cumulative cost (each ends its episode).
        collisions_wall: collisions nearest to an arena wall.
        collisions_static: collisions nearest to a static obstacle.
        collisions_moving: collisions nearest to a moving obstacle.
        filtered_steps: steps that went through a safety filter (0 without one).
        interventions: filtered steps on which the filter changed the action.
        episode_returns: undiscounted return of every finished episode.
        rollout_fps: env steps per second of each rollout's collection (policy inference
            + env + filter, no gradient updates).
    """

    steps: int = 0
    episodes: int = 0
    successes: int = 0
    collisions: int = 0
    collisions_wall: int = 0
    collisions_static: int = 0
    collisions_moving: int = 0
    filtered_steps: int = 0
    interventions: int = 0
    episode_returns: list[float] = field(default_factory=list)
    rollout_fps: list[float] = field(default_factory=list)

    @property
    def collisions_static_or_wall(self) -> int:
        """Collisions with anything that does not move (static obstacles and walls)."""
        return self.collisions_wall + self.collisions_static

    @property
    def success_rate(self) -> float:
        """Fraction of finished episodes that succeeded (NaN before the first)."""
        return self.successes / self.episodes if self.episodes else math.nan

    @property
    def intervention_rate(self) -> float:
        """Fraction of filtered steps the filter changed (NaN without a filter)."""
        return self.interventions / self.filtered_steps if self.filtered_steps else math.nan

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready totals, with the derived rates and summaries (NaN becomes ``None``)."""
        data = {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if f.name not in ("episode_returns", "rollout_fps")
        }
        returns = np.asarray(self.episode_returns, dtype=np.float64)
        data.update(
            collisions_static_or_wall=self.collisions_static_or_wall,
            success_rate=_finite_or_none(self.success_rate),
            intervention_rate=_finite_or_none(self.intervention_rate),
            mean_return=_finite_or_none(float(np.mean(returns))) if len(returns) else None,
            mean_return_last_100=(
                _finite_or_none(float(np.mean(returns[-100:]))) if len(returns) else None
            ),
            median_rollout_fps=(float(np.median(self.rollout_fps)) if self.rollout_fps else None),
        )
        return data


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


class SafetyMetricsCallback(BaseCallback):
    """Count collisions (by kind), successes and interventions; log them per rollout.

    Reads each step's ``infos`` and ``dones``: ``info["collision"]`` and
    ``info["collision_kind"]`` (:class:`~zcbf_gym.training.envs.CollisionKindWrapper`),
    ``info["filter_intervened"]`` when a filter is present, and the ``Monitor``'s
    ``info["episode"]["r"]`` at episode ends. At each rollout's end it records, for
    TensorBoard: ``safety/cumulative_cost`` (all collisions so far),
    ``safety/collisions_static_or_wall``, ``safety/collisions_wall``,
    ``safety/collisions_static``, ``safety/collisions_moving``,
    ``safety/intervention_rate`` (this rollout's) and
    ``safety/intervention_rate_cumulative``, ``safety/episodes`` and
    ``time/collection_fps`` (env steps/s of this rollout's collection).

    Attributes:
        counters: the running :class:`TrainingCounters`.
    """

    def __init__(self, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.counters = TrainingCounters()
        self._rollout_start = 0.0
        self._rollout_steps = 0
        self._rollout_filtered = 0
        self._rollout_interventions = 0

    def _on_rollout_start(self) -> None:
        self._rollout_start = time.perf_counter()
        self._rollout_steps = self._rollout_filtered = self._rollout_interventions = 0

    def _on_step(self) -> bool:
        infos: list[dict[str, Any]] = self.locals["infos"]
        dones = np.asarray(self.locals["dones"], dtype=bool)
        counters = self.counters
        counters.steps += len(infos)
        self._rollout_steps += len(infos)
        for info, done in zip(infos, dones, strict=True):
            self._count_step(info)
            if done:
                counters.episodes += 1
                counters.successes += bool(info.get("is_success", False))
                if "episode" in info:
                    counters.episode_returns.append(float(info["episode"]["r"]))
        return True

    def _count_step(self, info: dict[str, Any]) -> None:
        counters = self.counters
        if "filter_intervened" in info:
            counters.filtered_steps += 1
            self._rollout_filtered += 1
            intervened = bool(info["filter_intervened"])
            counters.interventions += intervened
            self._rollout_interventions += intervened
        if info.get("collision", False):
            counters.collisions += 1
            kind = info.get("collision_kind", "")
            if kind == "wall":
                counters.collisions_wall += 1
            elif kind == "static":
                counters.collisions_static += 1
            elif kind == "moving":
                counters.collisions_moving += 1

    def _on_rollout_end(self) -> None:
        elapsed = time.perf_counter() - self._rollout_start
        counters = self.counters
        if elapsed > 0.0 and self._rollout_steps:
            fps = self._rollout_steps / elapsed
            counters.rollout_fps.append(fps)
            self.logger.record("time/collection_fps", fps)
        record = self.logger.record
        record("safety/cumulative_cost", counters.collisions)
        record("safety/collisions_static_or_wall", counters.collisions_static_or_wall)
        record("safety/collisions_wall", counters.collisions_wall)
        record("safety/collisions_static", counters.collisions_static)
        record("safety/collisions_moving", counters.collisions_moving)
        record("safety/episodes", counters.episodes)
        if self._rollout_filtered:
            record("safety/intervention_rate", self._rollout_interventions / self._rollout_filtered)
            record("safety/intervention_rate_cumulative", counters.intervention_rate)
