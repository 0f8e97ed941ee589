"""The ``zcbf-gym`` command: run one episode and save pictures and a summary.

The entry point (:func:`main`) and the parser's assembly; each sub-command's arguments and
handler live beside what it runs:

- ``run`` (one episode through the safety filter: pictures, plots, a GIF and
  ``summary.json``) and ``enjoy`` (a model saved by ``train``, run like ``run``):
  :mod:`zcbf_gym.evaluation.run_command`;
- ``evaluate`` (the paper's comparison: methods x scenarios x seeds, tables and figures):
  :mod:`zcbf_gym.evaluation.command`;
- ``replay`` (a recorded bag or CARMEN log through the perception):
  :mod:`zcbf_gym.evaluation.replay_command`;
- ``train`` (PPO with or without the filter, :mod:`zcbf_gym.training`) and ``list`` (the
  scenarios, policies and filters): here, since importing :mod:`zcbf_gym.training` loads
  stable-baselines3 and torch (the ``rl`` extra), which every other command goes without.

``--plugin MODULE`` (repeatable, on ``run``, ``evaluate``, ``enjoy``, ``train`` and
``list``; a dotted module name or a ``.py`` path) is imported before anything else
(:mod:`zcbf_gym.plugins`), so the filter methods, barriers or obstacle motions it registers
are known to ``--filter``, ``--methods``, ``--scenario`` and ``--help``.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from typing import Any

import zcbf_gym
from zcbf_gym.evaluation.command import (
    add_evaluate_parser,
    add_plugin_argument,
    check_out,
    echo,
    fail,
)
from zcbf_gym.evaluation.replay_command import add_replay_parser
from zcbf_gym.evaluation.run_command import add_enjoy_parser, add_run_parser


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


def build_parser() -> argparse.ArgumentParser:
    """The ``zcbf-gym`` parser; its help lists the methods registered when it is built."""
    parser = argparse.ArgumentParser(prog="zcbf-gym", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=zcbf_gym.__version__)
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress")
    commands = parser.add_subparsers(dest="command", required=True)
    add_run_parser(commands)
    listing = commands.add_parser("list", help="list scenarios, policies and methods")
    add_plugin_argument(listing)
    listing.set_defaults(handler=_list, parser=listing)
    add_evaluate_parser(commands)
    add_replay_parser(commands)
    _add_train_parser(commands)
    add_enjoy_parser(commands)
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
