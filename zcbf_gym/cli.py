"""The ``zcbf-gym`` command: run one episode and save pictures and a summary.

``zcbf-gym run --scenario paper-dynamic --out out/ --gif`` drives the robot with a nominal
policy from :data:`zcbf_gym.policies.POLICIES` (default ``mpc``, the paper's goal-seeking
MPC, which ignores obstacles) through the safety filter (``--filter``, default
``cbf-zone``, the paper's full method; ``none`` passes the policy's action through) and
writes, in ``out/``: ``<scenario>.png`` (the last rendered frame with the driven path and
the filter's overlays), ``<scenario>_trajectory.png``, ``<scenario>_inputs.png`` (v and w
over time), ``<scenario>_solve_time.png`` (computation per step), ``<scenario>.gif`` with
``--gif``, and ``summary.json``. ``zcbf-gym list`` names the scenarios, policies and
filters.

``--plugin MODULE`` (repeatable, on ``run``, ``evaluate``, ``enjoy``, ``train`` and
``list``; a dotted module name or a ``.py`` path) is imported before anything else
(:mod:`zcbf_gym.plugins`), so the filter methods, barriers or obstacle motions it registers
are known to ``--filter``, ``--methods``, ``--scenario`` and ``--help``.

Other sub-commands: ``evaluate`` (the paper's comparison: methods x scenarios x seeds,
tables and figures; :mod:`zcbf_gym.evaluation.command`), ``train`` (PPO with or without
the filter; :mod:`zcbf_gym.training`), ``enjoy`` (run a saved model like ``run``) and
``replay`` (a recorded bag or CARMEN log through the perception;
:mod:`zcbf_gym.evaluation.replay_command`).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import zcbf_gym
from zcbf_gym.envs.registration import MAX_EPISODE_STEPS
from zcbf_gym.evaluation.command import (
    add_evaluate_parser,
    add_plugin_argument,
    check_out,
    fail,
    prepare_out,
)
from zcbf_gym.evaluation.replay_command import add_replay_parser

logger = logging.getLogger(__name__)

MAX_GIF_FRAMES = 400


def echo(text: str) -> None:
    """Write a command's result line to standard output (the CLI's only console output)."""
    sys.stdout.write(text + "\n")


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


def _run(args: argparse.Namespace) -> int:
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


def _list(args: argparse.Namespace) -> int:
    from zcbf_gym.envs.layouts import LAYOUT_NAMES

    echo("scenarios: " + ", ".join([*LAYOUT_NAMES, "random", "<file.yaml|json>"]))
    from zcbf_gym.control.methods import filter_method_names
    from zcbf_gym.evaluation.methods import METHODS
    from zcbf_gym.policies import POLICIES

    echo("policies: " + ", ".join(sorted(POLICIES)))
    echo("filters: " + ", ".join(filter_method_names()))
    echo("evaluation methods: " + ", ".join(METHODS))
    return 0


def _train(args: argparse.Namespace) -> int:
    from zcbf_gym.envs.generator import GenerationError
    from zcbf_gym.training import TrainConfig, train

    try:
        config = TrainConfig(
            filter_method=args.filter,
            learn_from=args.learn_from,
            total_timesteps=args.total_steps,
            n_envs=args.n_envs,
            seed=args.seed,
            n_static=args.n_static,
            n_dynamic=args.n_dynamic,
            arena_size=tuple(args.arena_size),
            max_episode_steps=args.max_episode_steps,
            n_steps=args.n_steps,
            batch_size=args.batch_size,
            n_epochs=args.n_epochs,
            learning_rate=args.learning_rate,
            checkpoint_freq=args.checkpoint_freq,
            vec_env=args.vec_env,
            start_method=args.start_method,
            tensorboard=not args.no_tensorboard,
            progress_bar=not args.quiet,
        )
    except (TypeError, ValueError) as error:
        fail(args, str(error))
    check_out(args, args.out)
    try:
        result = train(config, args.out, verbose=args.verbose)
    except GenerationError as error:
        fail(args, str(error))
    counters, throughput = result.summary["counters"], result.summary["throughput"]
    rate = counters["intervention_rate"]
    echo(
        f"PPO ({config.filter_method}, learn from {config.learn_from}): "
        f"{result.summary['timesteps']} steps at {throughput['steps_per_s']:.0f} steps/s, "
        f"{counters['episodes']} episodes, {counters['successes']} successes, "
        f"collisions {counters['collisions']} (static/wall {counters['collisions_static_or_wall']}"
        f", moving {counters['collisions_moving']}), "
        f"intervention rate {'-' if rate is None else f'{rate:.3f}'} -> {result.model_path}"
    )
    return 0


def _enjoy(args: argparse.Namespace) -> int:
    from zcbf_gym.policies import POLICIES, register_model_policy
    from zcbf_gym.training.policy import trained_filter_method

    model = Path(args.model)
    if not model.is_file():
        fail(args, f"--model {str(model)!r} is not a file")
    method = args.filter or trained_filter_method(model) or "none"
    name = register_model_policy(model)
    run_args = argparse.Namespace(**{**vars(args), "policy": name, "filter": method})
    try:
        return _run(run_args)
    finally:
        POLICIES.pop(name, None)


def _add_train_parser(commands: Any) -> None:
    from zcbf_gym.control.methods import filter_method_names

    train = commands.add_parser("train", help="train PPO (stable-baselines3) on random scenarios")
    train.add_argument("--out", default="runs/ppo", help="output directory (created)")
    train.add_argument(
        "--filter",
        default="cbf-zone",
        help=f"safety filter method: {'|'.join(filter_method_names())} ('none': no filter)",
    )
    train.add_argument(
        "--learn-from",
        default="policy",
        choices=["policy", "executed"],
        help="store the policy's sampled action (default) or the filter's executed one",
    )
    train.add_argument("--total-steps", type=int, default=200_000, help="env steps")
    train.add_argument("--n-envs", type=int, default=2, help="parallel envs")
    train.add_argument("--seed", type=int, default=0, help="seed of PPO and the envs")
    train.add_argument("--n-static", type=int, default=10, help="static obstacles per scenario")
    train.add_argument("--n-dynamic", type=int, default=2, help="moving obstacles per scenario")
    train.add_argument(
        "--arena-size",
        type=float,
        nargs=2,
        default=(10.0, 10.0),
        metavar=("W", "H"),
        help="random arena width and height [m]",
    )
    train.add_argument("--max-episode-steps", type=int, default=600, help="episode time limit")
    train.add_argument("--n-steps", type=int, default=1024, help="PPO steps per env per rollout")
    train.add_argument("--batch-size", type=int, default=64, help="PPO minibatch size")
    train.add_argument("--n-epochs", type=int, default=10, help="PPO epochs per rollout")
    train.add_argument("--learning-rate", type=float, default=3e-4, help="Adam step size")
    train.add_argument(
        "--checkpoint-freq",
        type=int,
        default=50_000,
        help="env steps between checkpoints (0: none)",
    )
    train.add_argument("--vec-env", default="auto", help="auto|dummy|subproc")
    train.add_argument(
        "--start-method", default=None, help="SubprocVecEnv start method (default: SB3's)"
    )
    train.add_argument("--no-tensorboard", action="store_true", help="no TensorBoard files")
    train.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    add_plugin_argument(train)
    train.set_defaults(handler=_train, parser=train)


def _add_barrier_argument(parser: argparse.ArgumentParser) -> None:
    from zcbf_gym.control.barriers import barrier_names

    parser.add_argument(
        "--barrier",
        default="radial",
        help=f"the filter's barrier, FilterConfig.distance_model: {', '.join(barrier_names())}"
        " or a --plugin's",
    )


def _add_enjoy_parser(commands: Any) -> None:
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
    enjoy.set_defaults(handler=_enjoy, parser=enjoy)


def build_parser() -> argparse.ArgumentParser:
    """The ``zcbf-gym`` parser; its help lists the methods registered when it is built."""
    from zcbf_gym.control.methods import filter_method_names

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
        "--filter",
        default="cbf-zone",
        help=f"safety filter method: {', '.join(filter_method_names())} ('none' passes)",
    )
    run.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    run.add_argument("--robot", default="turtlebot3_burger", help="robot preset")
    _add_barrier_argument(run)
    add_plugin_argument(run)
    run.set_defaults(handler=_run, parser=run)
    listing = commands.add_parser("list", help="list scenarios, policies and methods")
    add_plugin_argument(listing)
    listing.set_defaults(handler=_list, parser=listing)
    add_evaluate_parser(commands)
    add_replay_parser(commands)
    _add_train_parser(commands)
    _add_enjoy_parser(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``zcbf-gym`` console script; returns the exit status.

    The ``--plugin`` modules are imported before the parser is built, so that its help and
    every check of a method name see what they register.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    plugin_error = _load_plugins(argv)
    args = build_parser().parse_args(argv)
    if plugin_error:
        fail(args, plugin_error)
    if args.verbose:
        logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    return int(args.handler(args))


def _load_plugins(argv: list[str]) -> str:
    """Import the ``--plugin`` modules of ``argv``; the error line of the first that fails
    (reported once the parser is there to print it), or ``""``."""
    from zcbf_gym.plugins import PluginError, load_plugin

    pre = argparse.ArgumentParser(add_help=False, exit_on_error=False)
    pre.add_argument("--plugin", action="append", default=[])
    try:
        specs = pre.parse_known_args(argv)[0].plugin
    except argparse.ArgumentError:  # e.g. no value: the full parser reports it
        return ""
    for spec in specs:
        try:
            load_plugin(spec)
        except PluginError as error:
            return f"--plugin {spec!r}: {error}"
    return ""


if __name__ == "__main__":
    raise SystemExit(main())
