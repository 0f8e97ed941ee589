"""``zcbf-gym run`` and ``zcbf-gym enjoy``: one episode, pictures and a summary.

``zcbf-gym run --scenario paper-dynamic --out out/ --gif`` drives the robot with a nominal
policy from :data:`zcbf_gym.policies.POLICIES` (default ``mpc``, the paper's goal-seeking
MPC, which ignores obstacles) through the safety filter (``--filter``, default
``cbf-zone``, the paper's full method; ``none`` passes the policy's action through;
``--barrier`` its barrier) and writes, in ``out/``: ``<scenario>.png`` (the last rendered
frame with the driven path and the filter's overlays), ``<scenario>_trajectory.png``,
``<scenario>_inputs.png`` (v and w over time), ``<scenario>_solve_time.png`` (computation
per step), ``<scenario>.gif`` with ``--gif``, and ``summary.json``.

``zcbf-gym enjoy --model runs/ppo/model.zip`` runs a model saved by ``zcbf-gym train`` the
same way, through the filter it was trained with unless ``--filter`` names another.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import re
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from zcbf_gym.envs.registration import MAX_EPISODE_STEPS
from zcbf_gym.evaluation.command import add_plugin_argument, echo, fail, prepare_out

logger = logging.getLogger(__name__)

#: At most this many GIF frames: longer episodes keep every k-th frame.
MAX_GIF_FRAMES = 400


def add_run_parser(commands: Any) -> None:
    """Add the ``run`` sub-command to the ``zcbf-gym`` parser."""
    from zcbf_gym.control.methods import filter_method_names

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
        "--filter",
        default="cbf-zone",
        help=f"safety filter method: {', '.join(filter_method_names())} ('none' passes)",
    )
    run.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    run.add_argument("--robot", default="turtlebot3_burger", help="robot preset")
    _add_barrier_argument(run)
    add_plugin_argument(run)
    run.set_defaults(handler=run_command, parser=run)


def _add_barrier_argument(parser: argparse.ArgumentParser) -> None:
    from zcbf_gym.control.barriers import barrier_names

    parser.add_argument(
        "--barrier",
        default="radial",
        help=f"the filter's barrier, FilterConfig.distance_model: {', '.join(barrier_names())}"
        " or a --plugin's",
    )


def add_enjoy_parser(commands: Any) -> None:
    """Add the ``enjoy`` sub-command to the ``zcbf-gym`` parser."""
    enjoy = commands.add_parser("enjoy", help="run a trained model like 'run' runs a policy")
    enjoy.add_argument("--model", required=True, help="a model .zip saved by 'train'")
    enjoy.add_argument(
        "--filter", default=None, help="safety filter (default: the one it was trained with)"
    )
    enjoy.add_argument(
        "--scenario", default="paper-dynamic", help="layout name, 'random' or a scenario file"
    )
    enjoy.add_argument("--out", default="out", help="output directory (created)")
    enjoy.add_argument("--gif", action="store_true", help="also write an animated GIF")
    enjoy.add_argument("--seed", type=int, default=0, help="episode seed")
    enjoy.add_argument(
        "--max-steps", type=int, default=MAX_EPISODE_STEPS, help="time limit in control steps"
    )
    enjoy.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    enjoy.add_argument("--robot", default="turtlebot3_burger", help="robot preset")
    _add_barrier_argument(enjoy)
    add_plugin_argument(enjoy)
    enjoy.set_defaults(handler=enjoy_command, parser=enjoy)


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


def _check_run_args(args: argparse.Namespace) -> None:
    """Every value of ``run``/``enjoy`` that argparse cannot check, before any output."""
    from zcbf_gym.common import ROBOT_PRESETS
    from zcbf_gym.control.barriers import barrier_names
    from zcbf_gym.control.methods import filter_method_names
    from zcbf_gym.policies import POLICIES

    if args.policy not in POLICIES:
        fail(args, f"--policy: unknown policy {args.policy!r}; known: {sorted(POLICIES)}")
    if args.filter not in filter_method_names():
        known = list(filter_method_names())
        fail(args, f"--filter: unknown filter {args.filter!r}; known: {known}")
    if args.barrier not in barrier_names():
        fail(args, f"--barrier: unknown barrier {args.barrier!r}; known: {list(barrier_names())}")
    if args.max_steps < 1:
        fail(args, f"--max-steps must be >= 1, got {args.max_steps}")
    if args.seed < 0:
        fail(args, f"--seed must be >= 0, got {args.seed}")
    if args.robot not in ROBOT_PRESETS:
        fail(args, f"--robot: unknown preset {args.robot!r}; known: {sorted(ROBOT_PRESETS)}")


def run_command(args: argparse.Namespace) -> int:
    """Handler of ``zcbf-gym run``; bad input exits 2 with the usage and one line."""
    from zcbf_gym.evaluation import run_episode
    from zcbf_gym.policies import make_policy

    _check_run_args(args)
    try:
        env = _make_env(args)
    except (ValueError, TypeError, OSError) as error:  # a bad scenario name or file
        fail(args, f"--scenario {args.scenario!r}: {error}")
    try:
        out = prepare_out(args, args.out)
        policy = make_policy(args.policy, env)
        gif_stride = max(1, math.ceil(args.max_steps / MAX_GIF_FRAMES)) if args.gif else 0
        record = run_episode(
            env, policy, seed=args.seed, frame_every=gif_stride, progress=not args.quiet
        )
        stem = _output_stem(args.scenario)
        summary = record.summary()
        summary.update(scenario=summary["scenario"] or stem, policy=args.policy)
        summary["filter"] = args.filter
        if args.barrier != "radial":
            summary["barrier"] = args.barrier
        files = _write_outputs(env, record, out, stem, gif_stride)
        summary["files"] = {name: str(file) for name, file in files.items()}
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        logger.info("wrote %s", ", ".join(summary["files"].values()))
    finally:
        env.close()
    solve = summary["filter_solve_time"] or {"mean": float("nan")}
    echo(
        f"{summary['scenario']} ({args.policy} + {args.filter}): {summary['steps']} steps, "
        f"{summary['time']:.1f} s, goals {summary['goals_reached']}/{summary['num_goals']}, "
        f"collisions {summary['collisions']}, min clearance {summary['min_clearance']:.3f} m, "
        f"mean filter solve {solve['mean'] * 1e3:.2f} ms"
    )
    return 0


def _make_env(args: argparse.Namespace) -> gym.Env:
    from zcbf_gym.control.config import FilterConfig
    from zcbf_gym.wrappers import SafetyFilterWrapper

    env = gym.make(
        "zcbf_gym/Navigation-v0",
        scenario=args.scenario,
        robot=args.robot,
        render_mode="rgb_array",
        max_episode_steps=args.max_steps,
    )
    return SafetyFilterWrapper(env, FilterConfig(distance_model=args.barrier), method=args.filter)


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


def enjoy_command(args: argparse.Namespace) -> int:
    """Handler of ``zcbf-gym enjoy``: :func:`run_command` with the model as the policy."""
    from zcbf_gym.policies import POLICIES, register_model_policy
    from zcbf_gym.training.policy import trained_filter_method

    model = Path(args.model)
    if not model.is_file():
        fail(args, f"--model {str(model)!r} is not a file")
    method = args.filter or trained_filter_method(model) or "none"
    name = register_model_policy(model)
    run_args = argparse.Namespace(**{**vars(args), "policy": name, "filter": method})
    try:
        return run_command(run_args)
    finally:
        POLICIES.pop(name, None)
