"""The ``zcbf-gym`` command: run one episode and save pictures and a summary.

``zcbf-gym run --scenario paper-dynamic --out out/ --gif`` drives the robot with a policy
from :data:`POLICIES` (built-in: ``go-to-goal``, which ignores obstacles: it shows the
scenario and what an unfiltered controller does) and writes ``out/<scenario>.png`` (the
last frame with the driven path), ``out/<scenario>.gif`` with ``--gif``, and
``out/summary.json``. Other modules add policies with :func:`register_policy`.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import zcbf_gym
from zcbf_gym.registration import MAX_EPISODE_STEPS

logger = logging.getLogger(__name__)

Policy = Callable[[np.ndarray, dict[str, Any]], np.ndarray]
"""Maps ``(observation, info)`` to an action in ``[-1, 1]^2``."""
PolicyFactory = Callable[[gym.Env], Policy]
"""Builds a policy for an env; it may read ``env.unwrapped.scan`` and ``odometry_pose``."""

MAX_GIF_FRAMES = 400


def go_to_goal_policy(env: gym.Env) -> Policy:
    """Turn toward the current goal and drive at it, slowing down when pointing away.

    Uses only the observation (decoded with the env's :class:`ObservationLayout`):
    ``w = clip(2 * heading_error)`` and ``v = v_max * max(cos(heading_error), 0)``,
    reduced within 0.3 m of the goal. It knows nothing about obstacles.
    """
    layout = env.unwrapped.observation_layout
    robot = env.unwrapped.robot

    def policy(observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        dx, dy = layout.decode_goal(observation)
        heading_error = math.atan2(dy, dx)
        distance = math.hypot(dx, dy)
        w = float(np.clip(2.0 * heading_error, -robot.w_max, robot.w_max))
        v = robot.v_max * max(math.cos(heading_error), 0.0) * min(1.0, distance / 0.3)
        return robot.input_to_action(np.array([v, w])).astype(np.float32)

    return policy


POLICIES: dict[str, PolicyFactory] = {"go-to-goal": go_to_goal_policy}


def register_policy(name: str, factory: PolicyFactory) -> None:
    """Make ``factory`` selectable as ``zcbf-gym run --policy NAME``."""
    if not name or not isinstance(name, str):
        raise ValueError(f"policy name must be a non-empty str, got {name!r}")
    POLICIES[name] = factory


def _output_stem(scenario: str) -> str:
    """File-name stem for a layout name, ``random``, or a scenario file path."""
    path = Path(scenario)
    stem = path.stem if path.suffix.lower() in (".yaml", ".yml", ".json") else scenario
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", stem) or "scenario"


def run_episode(
    env: gym.Env,
    policy: Policy,
    *,
    seed: int | None,
    gif_stride: int = 0,
) -> tuple[dict[str, Any], np.ndarray, list[np.ndarray]]:
    """Run one episode until it ends (``env`` should carry a ``TimeLimit``).

    Returns the summary, the driven path ``(steps + 1, 2)`` [m] and the frames rendered
    every ``gif_stride`` steps (none when 0).
    """
    observation, info = env.reset(seed=seed)
    unwrapped = env.unwrapped
    path = [unwrapped.odometry_pose[:2]]
    frames = [env.render()] if gif_stride else []
    steps, total_reward, collisions = 0, 0.0, 0
    min_clearance = float(info["min_clearance"])
    terminated = truncated = False
    while not (terminated or truncated):
        action = policy(observation, info)
        observation, reward, terminated, truncated, info = env.step(action)
        steps += 1
        total_reward += float(reward)
        collisions += int(info["collision"])
        min_clearance = min(min_clearance, float(info["min_clearance"]))
        path.append(unwrapped.odometry_pose[:2])
        if gif_stride and (steps % gif_stride == 0 or terminated or truncated):
            frames.append(env.render())
    summary = {
        "scenario": unwrapped.scenario.name,
        "seed": seed,
        "steps": steps,
        "time": float(info["time"]),
        "goals_reached": int(info["goal_index"]),
        "num_goals": len(unwrapped.goals),
        "success": bool(info["is_success"]),
        "collisions": collisions,
        "min_clearance": min_clearance,
        "return": total_reward,
        "terminated": bool(terminated),
        "truncated": bool(truncated),
    }
    return summary, np.asarray(path), frames


def _save_picture(env: gym.Env, path: np.ndarray, target: Path) -> None:
    from PIL import Image

    from zcbf_gym.envs.rendering import PolylineOverlay

    if len(path) >= 2:
        # A few hundred vertices draw the same line as thousands.
        stride = max(1, len(path) // 500)
        points = tuple(map(tuple, np.vstack((path[::stride], path[-1:]))))
        env.unwrapped.set_render_overlay(
            "trajectory", [PolylineOverlay(points, color=(30, 90, 200), width=2)]
        )
    Image.fromarray(env.render()).save(target)


def _save_gif(frames: list[np.ndarray], frame_period: float, target: Path) -> None:
    from PIL import Image

    images = [Image.fromarray(frame) for frame in frames]
    images[0].save(
        target,
        save_all=True,
        append_images=images[1:],
        duration=max(20, round(1000.0 * frame_period)),
        loop=0,
    )


def _run(args: argparse.Namespace) -> int:
    if args.policy not in POLICIES:
        raise SystemExit(f"unknown policy {args.policy!r}; known: {sorted(POLICIES)}")
    if args.max_steps < 1:
        raise SystemExit(f"--max-steps must be >= 1, got {args.max_steps}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = gym.make(
        "zcbf_gym/Navigation-v0",
        scenario=args.scenario,
        robot=args.robot,
        render_mode="rgb_array",
        max_episode_steps=args.max_steps,
    )
    try:
        policy = POLICIES[args.policy](env)
        gif_stride = max(1, math.ceil(args.max_steps / MAX_GIF_FRAMES)) if args.gif else 0
        summary, path, frames = run_episode(env, policy, seed=args.seed, gif_stride=gif_stride)
        stem = _output_stem(args.scenario)
        summary["scenario"] = summary["scenario"] or stem
        summary["policy"] = args.policy
        files = {"picture": out / f"{stem}.png", "summary": out / "summary.json"}
        _save_picture(env, path, files["picture"])
        if args.gif:
            files["gif"] = out / f"{stem}.gif"
            period = env.unwrapped.control_period * gif_stride
            _save_gif(frames, period, files["gif"])
        summary["files"] = {name: str(file) for name, file in files.items()}
        files["summary"].write_text(json.dumps(summary, indent=2) + "\n")
        logger.info("wrote %s", ", ".join(summary["files"].values()))
    finally:
        env.close()
    print(  # noqa: T201 - the command's one line of output
        f"{summary['scenario']}: {summary['steps']} steps, {summary['time']:.1f} s, "
        f"goals {summary['goals_reached']}/{summary['num_goals']}, "
        f"collisions {summary['collisions']}, min clearance {summary['min_clearance']:.3f} m"
    )
    return 0


def _list(args: argparse.Namespace) -> int:
    from zcbf_gym.envs.layouts import LAYOUT_NAMES

    print("scenarios:", ", ".join([*LAYOUT_NAMES, "random", "<file.yaml|json>"]))  # noqa: T201
    print("policies:", ", ".join(sorted(POLICIES)))  # noqa: T201
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="zcbf-gym", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=zcbf_gym.__version__)
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress")
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="run one episode and save pictures and a summary")
    run.add_argument(
        "--scenario",
        default="paper-dynamic",
        help="layout name, 'random' or a YAML/JSON scenario file",
    )
    run.add_argument("--out", default="out", help="output directory (created)")
    run.add_argument("--gif", action="store_true", help="also write an animated GIF")
    run.add_argument("--seed", type=int, default=0, help="episode seed")
    run.add_argument(
        "--max-steps", type=int, default=MAX_EPISODE_STEPS, help="time limit in control steps"
    )
    run.add_argument("--policy", default="go-to-goal", help="policy name (see 'list')")
    run.add_argument("--robot", default="turtlebot3_burger", help="robot preset")
    run.set_defaults(handler=_run)
    listing = commands.add_parser("list", help="list scenarios and policies")
    listing.set_defaults(handler=_list)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``zcbf-gym`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    if args.verbose:
        logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    return int(args.handler(args))


if __name__ == "__main__":
    raise SystemExit(main())
