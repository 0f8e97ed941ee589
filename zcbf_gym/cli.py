"""The ``zcbf-gym`` command: run one episode and save pictures and a summary.

``zcbf-gym run --scenario paper-dynamic --out out/ --gif`` drives the robot with a nominal
policy from :data:`zcbf_gym.evaluation.POLICIES` (default ``mpc``, the paper's goal-seeking
MPC, which ignores obstacles) through the safety filter (``--filter``, default
``cbf-zone``, the paper's full method; ``none`` passes the policy's action through) and
writes, in ``out/``: ``<scenario>.png`` (the last rendered frame with the driven path and
the filter's overlays), ``<scenario>_trajectory.png``, ``<scenario>_inputs.png`` (v and w
over time), ``<scenario>_solve_time.png`` (computation per step), ``<scenario>.gif`` with
``--gif``, and ``summary.json``. ``zcbf-gym list`` names the scenarios, policies and
filters.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import zcbf_gym
from zcbf_gym.evaluation.command import add_evaluate_parser
from zcbf_gym.registration import MAX_EPISODE_STEPS

logger = logging.getLogger(__name__)

MAX_GIF_FRAMES = 400


def _output_stem(scenario: str) -> str:
    """File-name stem for a layout name, ``random``, or a scenario file path."""
    path = Path(scenario)
    stem = path.stem if path.suffix.lower() in (".yaml", ".yml", ".json") else scenario
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", stem) or "scenario"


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
    from zcbf_gym.control.filter import FILTER_METHODS
    from zcbf_gym.evaluation import POLICIES, make_policy, run_episode

    if args.policy not in POLICIES:
        raise SystemExit(f"unknown policy {args.policy!r}; known: {sorted(POLICIES)}")
    if args.filter not in FILTER_METHODS:
        raise SystemExit(f"unknown filter {args.filter!r}; known: {list(FILTER_METHODS)}")
    if args.max_steps < 1:
        raise SystemExit(f"--max-steps must be >= 1, got {args.max_steps}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = _make_env(args)
    try:
        policy = make_policy(args.policy, env)
        gif_stride = max(1, math.ceil(args.max_steps / MAX_GIF_FRAMES)) if args.gif else 0
        record = run_episode(
            env, policy, seed=args.seed, frame_every=gif_stride, progress=not args.quiet
        )
        stem = _output_stem(args.scenario)
        summary = record.summary()
        summary.update(scenario=summary["scenario"] or stem, policy=args.policy)
        summary["filter"] = args.filter
        files = _write_outputs(env, record, out, stem, gif_stride)
        summary["files"] = {name: str(file) for name, file in files.items()}
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        logger.info("wrote %s", ", ".join(summary["files"].values()))
    finally:
        env.close()
    solve = summary["filter_solve_time"] or {"mean": float("nan")}
    print(  # noqa: T201 - the command's one line of output
        f"{summary['scenario']} ({args.policy} + {args.filter}): {summary['steps']} steps, "
        f"{summary['time']:.1f} s, goals {summary['goals_reached']}/{summary['num_goals']}, "
        f"collisions {summary['collisions']}, min clearance {summary['min_clearance']:.3f} m, "
        f"mean filter solve {solve['mean'] * 1e3:.2f} ms"
    )
    return 0


def _make_env(args: argparse.Namespace) -> gym.Env:
    from zcbf_gym.wrappers import SafetyFilterWrapper

    env = gym.make(
        "zcbf_gym/Navigation-v0",
        scenario=args.scenario,
        robot=args.robot,
        render_mode="rgb_array",
        max_episode_steps=args.max_steps,
    )
    return SafetyFilterWrapper(env, method=args.filter)


def _write_outputs(
    env: gym.Env, record: Any, out: Path, stem: str, gif_stride: int
) -> dict[str, Path]:
    files = {"picture": out / f"{stem}.png", "summary": out / "summary.json"}
    _save_picture(env, record.poses[:, :2], files["picture"])
    if gif_stride:
        files["gif"] = out / f"{stem}.gif"
        _save_gif(record.frames, env.unwrapped.control_period * gif_stride, files["gif"])
    try:
        from zcbf_gym.evaluation import plots
    except ImportError:  # pragma: no cover - depends on the extra
        logger.warning("matplotlib is missing: no plots (pip install 'zcbf_gym[plot]')")
        return files
    files["trajectory"] = out / f"{stem}_trajectory.png"
    files["inputs"] = out / f"{stem}_inputs.png"
    files["solve_time"] = out / f"{stem}_solve_time.png"
    plots.save_trajectory(record, files["trajectory"])
    plots.save_inputs(record, env.unwrapped.robot, files["inputs"])
    plots.save_solve_times(record, files["solve_time"])
    return files


def _list(args: argparse.Namespace) -> int:
    from zcbf_gym.envs.layouts import LAYOUT_NAMES

    print("scenarios:", ", ".join([*LAYOUT_NAMES, "random", "<file.yaml|json>"]))  # noqa: T201
    from zcbf_gym.control.filter import FILTER_METHODS
    from zcbf_gym.evaluation import POLICIES

    print("policies:", ", ".join(sorted(POLICIES)))  # noqa: T201
    print("filters:", ", ".join(FILTER_METHODS))  # noqa: T201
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
    run.add_argument("--policy", default="mpc", help="nominal policy name (see 'list')")
    run.add_argument(
        "--filter", default="cbf-zone", help="safety filter method (see 'list'); 'none' passes"
    )
    run.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    run.add_argument("--robot", default="turtlebot3_burger", help="robot preset")
    run.set_defaults(handler=_run)
    listing = commands.add_parser("list", help="list scenarios and policies")
    listing.set_defaults(handler=_list)
    add_evaluate_parser(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``zcbf-gym`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    if args.verbose:
        logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    return int(args.handler(args))


if __name__ == "__main__":
    raise SystemExit(main())
