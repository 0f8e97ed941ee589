"""``zcbf-gym evaluate``: the paper's comparison (methods x scenarios x seeds) end to end.

``zcbf-gym evaluate --out results/paper`` runs the five methods of the paper on its layouts,
writes one JSON + CSV per episode and an index to ``results/paper``, the tables (Markdown
and CSV) to ``results/paper/tables`` and the figures to ``results/paper/figures``. Finished
episodes are not rerun, so an interrupted evaluation resumes where it stopped and adding
seeds or methods only runs the new episodes. ``--suite random`` runs the random-scenario
benchmark instead; ``--ray local`` or ``--ray ADDRESS`` runs the episodes as Ray tasks.
``--policy runs/ppo/model.zip`` drives the filtering methods with a trained model instead
of the built-in MPC: ``zcbf-gym evaluate --suite random --density 10,2 --methods
cbf-zone,none --policy runs/ppo/model.zip`` evaluates PPO as it was trained.
``--rebuild`` runs nothing and indexes every episode in ``--out``, for results that several
invocations (other methods, counts or machines) wrote into one folder. ``--plugin MODULE``
(repeatable) imports a module that registers more filter methods (or barriers, motions)
first: ``--methods`` and ``--help`` then know them, and so do the worker processes.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn


# ---------------------------------------------------------------- shared argument checks
class UsageError(SystemExit):
    """A bad command-line value: exit status 2, like argparse's own errors.

    ``str()`` is the printed line (``"zcbf-gym run: error: ..."``) so that callers of
    :func:`zcbf_gym.cli.main` can match it; the status stays 2.
    """

    def __init__(self, line: str) -> None:
        super().__init__(2)
        self.line = line

    def __str__(self) -> str:
        return self.line


def fail(args: argparse.Namespace, message: str) -> NoReturn:
    """Print the sub-command's usage and ``<prog>: error: <message>``, exit with status 2.

    What argparse does for a bad type, for the checks it cannot do (values that depend on
    each other, files, registries): one line instead of a traceback.
    """
    parser: argparse.ArgumentParser = args.parser
    line = f"{parser.prog}: error: {message}"
    sys.stderr.write(parser.format_usage() + line + "\n")
    raise UsageError(line)


def echo(text: str) -> None:
    """Write a command's result line to standard output (the CLI's only console output)."""
    sys.stdout.write(text + "\n")


def add_plugin_argument(parser: argparse.ArgumentParser) -> None:
    """``--plugin MODULE`` (repeatable): :func:`zcbf_gym.cli.main` imports it first."""
    parser.add_argument(
        "--plugin",
        action="append",
        default=[],
        metavar="MODULE",
        help="import a module (dotted name or .py path) that registers filter methods, "
        "barriers or obstacle motions before anything else; repeatable",
    )


def check_scenarios(args: argparse.Namespace, option: str, specs: Sequence[str]) -> None:
    """Resolve every scenario spec once (layouts, ``random``, files) before any output."""
    import numpy as np

    from zcbf_gym.envs.generator import resolve_scenario

    for spec in specs:
        try:
            resolve_scenario(spec, np.random.default_rng(0))
        except (ValueError, TypeError, OSError) as error:
            fail(args, f"{option} {spec!r}: {error}")


def check_out(args: argparse.Namespace, out: str | os.PathLike[str]) -> Path:
    """Refuse an ``--out`` that cannot become a writable directory, creating nothing.

    An existing path must be a writable directory; otherwise its nearest existing
    ancestor must be one (``mkdir -p`` will then succeed).
    """
    path = Path(out)
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        fail(args, f"--out {str(path)!r}: {str(existing)!r} is a file, not a directory")
    if not os.access(existing, os.W_OK | os.X_OK):
        what = "the directory" if existing == path else f"its parent {str(existing)!r}"
        fail(args, f"--out {str(path)!r}: {what} is not writable")
    return path


def prepare_out(args: argparse.Namespace, out: str | os.PathLike[str]) -> Path:
    """:func:`check_out`, then create the directory (with parents).

    Call it after every other check: a refused command line leaves no directory behind.
    """
    path = check_out(args, out)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:  # e.g. a read-only file system that os.access misjudges
        fail(args, f"--out {str(path)!r}: cannot create the directory ({error.strerror})")
    return path


def _seeds(text: str) -> list[int]:
    """``"0,1,2"`` or ``"0-4"`` (inclusive) -> seeds."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if "-" in part:
            low, high = (int(v) for v in part.split("-", 1))
            seeds += range(low, high + 1)
        elif part:
            seeds.append(int(part))
    if not seeds or min(seeds) < 0:  # argparse turns this into "error: argument --seeds"
        raise argparse.ArgumentTypeError(f"seeds must be ints >= 0 like '0,1' or '0-4': {text!r}")
    return seeds


def _names(text: str) -> list[str]:
    return [name.strip() for name in text.split(",") if name.strip()]


def _density(text: str) -> tuple[int, int]:
    """``"10,2"`` -> (10 static, 2 moving obstacles)."""
    from zcbf_gym.envs.generator import MAX_OBSTACLES

    try:
        n_static, n_dynamic = (int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"a density is 'STATIC,MOVING' like '10,2', got {text!r}"
        ) from None
    if n_static < 0 or n_dynamic < 0 or not 1 <= n_static + n_dynamic <= MAX_OBSTACLES:
        raise argparse.ArgumentTypeError(
            f"a density needs counts >= 0 with a sum in [1, {MAX_OBSTACLES}]: {text!r}"
        )
    return n_static, n_dynamic


def _policy(args: argparse.Namespace, text: str) -> str:
    """``--policy``: a saved model (a path ending in .zip) or a registered policy name."""
    from zcbf_gym.policies import MODEL_POLICY_PREFIX, POLICIES

    if not text:
        return ""
    if text.endswith(".zip") or text.startswith(MODEL_POLICY_PREFIX):
        path = Path(text.removeprefix(MODEL_POLICY_PREFIX))
        if not path.is_file():
            fail(args, f"--policy: model file {str(path)!r} does not exist")
        # Absolute: worker processes may run elsewhere (Ray) and the key must not
        # depend on the working directory spelling.
        return f"{MODEL_POLICY_PREFIX}{path.resolve()}"
    if text not in POLICIES:
        fail(args, f"--policy {text!r}: not a .zip model nor one of {sorted(POLICIES)}")
    return text


def evaluate_command(args: argparse.Namespace) -> int:
    """Handler of ``zcbf-gym evaluate``."""
    from zcbf_gym.evaluation.methods import METHODS, PAPER_METHODS
    from zcbf_gym.evaluation.suites import (
        PAPER_SCENARIOS,
        RANDOM_DENSITIES,
        evaluate,
        paper_jobs,
        random_jobs,
        rebuild,
    )

    if args.rebuild:
        check_out(args, args.out)
        try:
            result = rebuild(args.out, figures=not args.no_figures)
        except FileNotFoundError as error:
            fail(args, f"--rebuild: {error}")
        sys.stdout.write(
            f"{len(result.report.index)} episodes on disk -> {args.out}; tables: "
            f"{', '.join(str(p) for p in result.tables.values())}; {len(result.figures)} figures\n"
        )
        return 0
    methods = list(PAPER_METHODS) if args.methods == "paper" else _names(args.methods)
    if args.methods == "all":
        methods = list(METHODS)
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        fail(args, f"--methods: unknown methods {unknown}; known: {', '.join(METHODS)}")
    if args.max_steps < 1:
        fail(args, f"--max-steps must be >= 1, got {args.max_steps}")
    if args.workers is not None and args.workers < 1:
        fail(args, f"--workers must be >= 1, got {args.workers}")
    policy = _policy(args, args.policy)
    try:
        if args.suite == "random":
            densities = args.density or RANDOM_DENSITIES
            jobs = random_jobs(methods, args.count, args.max_steps, densities, args.first_seed,
                               policy, args.barrier)  # fmt: skip
        else:
            scenarios = _names(args.scenarios) if args.scenarios else list(PAPER_SCENARIOS)
            check_scenarios(args, "--scenarios", scenarios)
            jobs = paper_jobs(methods, args.seeds, args.max_steps, scenarios, policy,
                              args.barrier)  # fmt: skip
    except ValueError as error:  # random_jobs' and Job's checks (count, seed, policy, barrier)
        fail(args, str(error))
    check_out(args, args.out)
    backend = "ray" if args.ray else ("serial" if args.workers == 1 else "process")
    result = evaluate(jobs, args.out, backend=backend, workers=args.workers,
                      ray_address=args.ray, figures=not args.no_figures,
                      progress=not args.quiet)  # fmt: skip
    report = result.report
    sys.stdout.write(
        f"{len(report.index)} episodes ({len(report.ran)} run, {len(report.skipped)} resumed) "
        f"-> {report.out}; tables: {', '.join(str(p) for p in result.tables.values()) or '-'}; "
        f"{len(result.figures)} figures"
        "\n"
    )
    return 0


def add_evaluate_parser(commands: Any) -> None:
    """Register ``evaluate`` on the ``zcbf-gym`` sub-command parser."""
    from zcbf_gym.control.barriers import barrier_names
    from zcbf_gym.evaluation.methods import METHODS

    parser = commands.add_parser(
        "evaluate", help="compare the methods of the paper: episodes, tables, figures"
    )
    parser.add_argument("--out", default="results/paper", help="results folder (resumable)")
    parser.add_argument(
        "--methods",
        default="paper",
        help=f"comma-separated method names ({', '.join(METHODS)}), 'paper' (the five of "
        "the paper) or 'all'",
    )
    parser.add_argument("--suite", choices=["paper", "random"], default="paper")
    parser.add_argument(
        "--scenarios", default="", help="paper suite: comma-separated layouts/files (default all)"
    )
    parser.add_argument("--seeds", type=_seeds, default=[0], help="paper suite: '0,1' or '0-4'")
    parser.add_argument(
        "--count", type=int, default=100, help="random suite: scenarios per density"
    )
    parser.add_argument(
        "--density",
        type=_density,
        action="append",
        metavar="STATIC,MOVING",
        help="random suite: obstacle counts, repeatable (default: 5/20/40 static x 0/5 moving)",
    )
    parser.add_argument(
        "--first-seed", type=int, default=0, help="random suite: seed of the first scenario"
    )
    parser.add_argument(
        "--policy",
        default="",
        help="nominal policy of the filtering methods: a model .zip saved by 'zcbf-gym "
        "train' or a built-in name (mpc, clf, go-to-goal); default: each method's own",
    )
    parser.add_argument(
        "--barrier",
        default="",
        help=f"the filters' barrier, FilterConfig.distance_model ({', '.join(barrier_names())}, "
        "or a --plugin's); default radial. One barrier per --out folder: the tables do not "
        "tell barriers apart",
    )
    parser.add_argument("--max-steps", type=int, default=3000, help="time limit per episode")
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        help="parallel episodes (default: CPU count; 1: serial)",
    )
    parser.add_argument(
        "--ray", default=None, metavar="ADDRESS", help="run on Ray: 'local' or a cluster address"
    )
    parser.add_argument("--no-figures", action="store_true", help="tables only")
    parser.add_argument(
        "--rebuild",
        action="store_true",
        help="run nothing: index, tables and figures of every episode already in --out "
        "(gathers what several runs wrote into one folder)",
    )
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    add_plugin_argument(parser)
    parser.set_defaults(handler=evaluate_command, parser=parser)
