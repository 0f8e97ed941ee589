"""Which episodes an evaluation runs (the paper's layouts or the random suite), and the
whole pipeline: run (resumable, parallel) -> tables -> figures.

``paper``: the paper's layouts (``paper-static-1/5/10/20``, ``paper-dynamic``) for every
method and seed. ``random``: for each density of :data:`RANDOM_DENSITIES` (5, 20, 40 static
obstacles, each with 0 and 5 moving ones) ``count`` seeded random scenarios (seed ``i``
draws scenario ``i``, the same for every method), labelled ``random-s<static>-d<moving>``.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from zcbf_gym.common.validation import check_int
from zcbf_gym.evaluation.runner import Job, RunReport, episode_path, run_jobs

logger = logging.getLogger(__name__)

PAPER_SCENARIOS = ("paper-static-1", "paper-static-5", "paper-static-10", "paper-static-20",
                   "paper-dynamic")  # fmt: skip
RANDOM_DENSITIES = ((5, 0), (5, 5), (20, 0), (20, 5), (40, 0), (40, 5))
RANDOM_SUITE_COUNT = 100
SUITES = ("paper", "random")


def paper_jobs(
    methods: Sequence[str], seeds: Sequence[int], max_steps: int,
    scenarios: Sequence[str] = PAPER_SCENARIOS, policy: str = "", barrier: str = "",
) -> list[Job]:  # fmt: skip
    """Every method on every scenario with every seed (``policy``, ``barrier``: see
    :class:`Job`)."""
    return [Job(m, s, int(seed), max_steps, policy=policy, barrier=barrier)
            for s in scenarios for m in methods for seed in seeds]  # fmt: skip


def random_jobs(
    methods: Sequence[str],
    count: int,
    max_steps: int,
    densities: Sequence[tuple[int, int]] = RANDOM_DENSITIES,
    first_seed: int = 0,
    policy: str = "",
    barrier: str = "",
) -> list[Job]:
    """``count`` seeded random scenarios per density, every method on each.

    The generator's arena is sized for the density (10 x 10 m up to 25 obstacles, as in
    ``zcbf-gym train``; 14 x 14 m beyond) so the generator's gap rules stay satisfiable.
    Seeds ``first_seed, ..., first_seed + count - 1`` draw the scenarios. ``policy``
    replaces the methods' nominal policy and ``barrier`` the filter's (see :class:`Job`).
    """
    check_int("", "count", count, low=1)
    check_int("", "first_seed", first_seed, low=0)
    jobs = []
    for n_static, n_dynamic in densities:
        size = 10.0 if n_static + n_dynamic <= 25 else 14.0
        generator = (("n_static", n_static), ("n_dynamic", n_dynamic),
                     ("arena_size", (size, size)))  # fmt: skip
        label = f"random-s{n_static}-d{n_dynamic}"
        for seed in range(first_seed, first_seed + count):
            jobs += [Job(m, label, seed, max_steps, generator, policy, barrier) for m in methods]
    return jobs


@dataclass
class EvaluationResult:
    """Files an evaluation wrote, and the run report."""

    report: RunReport
    tables: dict[str, Path]
    figures: list[Path]


def evaluate(
    jobs: Sequence[Job],
    out: Path | str,
    *,
    backend: str = "process",
    workers: int | None = None,
    ray_address: str | None = None,
    figures: bool = True,
    progress: bool = True,
) -> EvaluationResult:
    """Run the jobs not yet in ``out``, then write ``out/tables`` and ``out/figures``."""
    out = Path(out)
    report = run_jobs(jobs, out, backend=backend, workers=workers, ray_address=ray_address,
                      progress=progress)  # fmt: skip
    tables, written = _write_outputs(out, report.index, figures)
    return EvaluationResult(report, tables, written)


def rebuild(out: Path | str, *, figures: bool = True) -> EvaluationResult:
    """Index, tables and figures of every episode already in ``out``; runs nothing.

    For results gathered by several invocations (different methods, counts or machines
    writing into one folder): each invocation's index lists its own jobs only, this one
    lists them all.
    """
    from zcbf_gym.evaluation.runner import index_row, write_index

    out = Path(out)
    files = sorted((out / "episodes").glob("*.json"))
    if not files:
        raise FileNotFoundError(f"no episodes in {str(out / 'episodes')!r}")
    rows = [index_row(json.loads(path.read_text())) for path in files]
    write_index(out, rows)
    tables, written = _write_outputs(out, rows, figures)
    report = RunReport(ran=[], skipped=[row["key"] for row in rows], index=rows, out=out)
    return EvaluationResult(report, tables, written)


def _write_outputs(
    out: Path, rows: Sequence[dict], figures: bool
) -> tuple[dict[str, Path], list[Path]]:
    from zcbf_gym.evaluation.tables import write_tables

    tables = write_tables(rows, out / "tables")
    written: list[Path] = []
    if figures:
        try:
            from zcbf_gym.evaluation.figures import write_figures
        except ImportError:  # pragma: no cover - depends on the plot extra
            logger.warning("matplotlib is missing: no figures (pip install 'zcbf_gym[plot]')")
        else:
            payloads = [json.loads(episode_path(out, row["key"]).read_text())
                        for row in rows if not row.get("generator")]  # fmt: skip
            written = write_figures(payloads, out / "figures")
    return tables, written
