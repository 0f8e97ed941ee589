"""The paper's tables (and the outcome tables around them) from the runner's index rows.

- Table II: mean controller time per step [s] on ``paper-static-1/5/10/20``: the filter's
  optimisation time (QP, MPC, learning; perception excluded) plus the nominal policy's time
  for the methods whose nominal input is part of the controller (see
  :mod:`~zcbf_gym.evaluation.methods`); averaged over steps, then over seeds.
- Table III: time [s] at which each goal was reached, mean over the seeds that reached it;
  ``-`` where none did, ``(k/n)`` appended when only k of n seeds did.
- Outcomes: per method and scenario, success rate, collisions, smallest clearance, time
  to the last goal (mean over the successful episodes), that time over the straight-line
  lower bound (distance / v_max, successful episodes), intervention
  rate, controller and whole filter step time.
- Random suite: the outcome figures per obstacle density (``n_static``, ``n_dynamic``), and
  a summary with one row per method: its success rate at every density side by side, the
  episodes per density and all its collisions.

Each table is returned as ``(header, rows)`` of strings and written as Markdown and CSV.
"""

from __future__ import annotations

import csv
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from zcbf_gym.evaluation.methods import METHODS

TABLE_II_LAYOUTS = {1: "paper-static-1", 5: "paper-static-5", 10: "paper-static-10",
                    20: "paper-static-20"}  # fmt: skip
#: The goals of each layout in Table III (the paper's columns).
TABLE_III_LAYOUTS = ("paper-static-1", "paper-static-5", "paper-static-10", "paper-static-20")
MISSING = "-"

Table = tuple[list[str], list[list[str]]]


def _label(method: str) -> str:
    return METHODS[method].label if method in METHODS else method


def _methods(rows: Sequence[dict[str, Any]]) -> list[str]:
    present = {row["method"] for row in rows}
    return [m for m in METHODS if m in present] + sorted(present - set(METHODS))


def _mean(values: Sequence[float | None]) -> float | None:
    finite = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.mean(finite)) if finite else None


def _fmt(value: float | None, digits: int = 4) -> str:
    return MISSING if value is None else f"{value:.{digits}g}"


def _group(rows: Sequence[dict[str, Any]], *keys: str) -> dict[tuple, list[dict[str, Any]]]:
    groups: dict[tuple, list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        groups[tuple(row[k] for k in keys)].append(row)
    return groups


def table_ii(rows: Sequence[dict[str, Any]]) -> Table:
    """Mean controller time per step [s] by method and obstacle count (module docstring)."""
    groups = _group(rows, "method", "scenario")
    header = ["method", *(f"{n} obs" for n in TABLE_II_LAYOUTS)]
    body = [
        [_label(method)] + [
            _fmt(_mean([r["controller_time_mean"] for r in groups.get((method, layout), [])]))
            for layout in TABLE_II_LAYOUTS.values()
        ]
        for method in _methods(rows)
    ]  # fmt: skip
    return header, body


def table_iii(rows: Sequence[dict[str, Any]]) -> Table:
    """Time [s] to reach each goal by method (``-``: no seed reached it)."""
    groups = _group(rows, "method", "scenario")
    columns = []
    for layout in TABLE_III_LAYOUTS:
        count = max((r["num_goals"] for r in rows if r["scenario"] == layout), default=0)
        columns += [(layout, k) for k in range(count)]
    header = ["method", *(f"{layout.rsplit('-', 1)[-1]}: p{k + 1}" for layout, k in columns)]
    body = []
    for method in _methods(rows):
        cells = [_label(method)]
        for layout, k in columns:
            episodes = groups.get((method, layout), [])
            reached = [r["goal_times"][k] for r in episodes if len(r["goal_times"]) > k]
            cell = _fmt(_mean(reached), 4)
            if reached and len(reached) < len(episodes):
                cell += f" ({len(reached)}/{len(episodes)})"
            cells.append(cell)
        body.append(cells)
    return header, body


OUTCOME_HEADER = ["episodes", "success rate", "collisions", "min clearance [m]",
                  "time to goal [s]", "time / lower bound", "intervention rate",
                  "controller time [s]", "filter step time [s]"]  # fmt: skip


def _outcomes(episodes: list[dict[str, Any]]) -> list[str]:
    clearances = [r["min_clearance"] for r in episodes]
    return [
        str(len(episodes)),
        f"{np.mean([bool(r['success']) for r in episodes]):.2f}",
        str(int(sum(r["collisions"] for r in episodes))),
        _fmt(float(np.min(clearances)) if clearances else None, 3),
        _fmt(_mean([r["time"] for r in episodes if r["success"]]), 3),
        _fmt(_mean([r["time_ratio"] for r in episodes]), 3),
        _fmt(_mean([r["intervention_rate"] for r in episodes]), 3),
        _fmt(_mean([r["controller_time_mean"] for r in episodes])),
        _fmt(_mean([r["filter_step_time_mean"] for r in episodes])),
    ]


def outcome_table(rows: Sequence[dict[str, Any]]) -> Table:
    """Outcomes per scenario and method, scenarios in order of first appearance."""
    groups = _group(rows, "scenario", "method")
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows if not r.get("generator")))
    body = [
        [scenario, _label(method), *_outcomes(groups[(scenario, method)])]
        for scenario in scenarios
        for method in _methods(rows)
        if (scenario, method) in groups
    ]
    return ["scenario", "method", *OUTCOME_HEADER], body


def _density_groups(rows: Sequence[dict[str, Any]]) -> dict[tuple, list[dict[str, Any]]]:
    """Random-suite rows grouped by ``(n_static, n_dynamic, method)``."""
    groups: dict[tuple, list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        if settings := row.get("generator"):
            key = (settings.get("n_static"), settings.get("n_dynamic"), row["method"])
            groups[key].append(row)
    return groups


def random_suite_table(rows: Sequence[dict[str, Any]]) -> Table:
    """Outcomes per random-suite density (``n_static``, ``n_dynamic``) and method."""
    groups = _density_groups(rows)
    order = {name: i for i, name in enumerate(METHODS)}
    keys = sorted(groups, key=lambda k: (k[0], k[1], order.get(k[2], len(order)), k[2]))
    body = [[str(k[0]), str(k[1]), _label(k[2]), *_outcomes(groups[k])] for k in keys]
    return ["static", "moving", "method", *OUTCOME_HEADER], body


def random_suite_summary(rows: Sequence[dict[str, Any]]) -> Table:
    """One row per method: episodes per density (``min-max`` where they differ), the success
    rate at each density (``-`` where it has none) and its collisions over all densities."""
    groups = _density_groups(rows)
    densities = sorted({key[:2] for key in groups})
    header = ["method", "episodes per density"]
    header += [f"{static} static, {moving} moving" for static, moving in densities]
    body = []
    for method in _methods([r for r in rows if r.get("generator")]):
        cells = [groups.get((*density, method), []) for density in densities]
        counts = sorted(len(episodes) for episodes in cells)
        success = [
            f"{np.mean([bool(r['success']) for r in episodes]):.2f}" if episodes else MISSING
            for episodes in cells
        ]
        collisions = sum(r["collisions"] for episodes in cells for r in episodes)
        count = str(counts[0]) if counts[0] == counts[-1] else f"{counts[0]}-{counts[-1]}"
        body.append([_label(method), count, *success, str(int(collisions))])
    return [*header, "collisions"], body


def to_markdown(table: Table) -> str:
    header, body = table
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return "\n".join(lines) + "\n"


def write_table(table: Table, target_stem: Path, title: str) -> tuple[Path, Path]:
    """Write ``<stem>.md`` (with a title line) and ``<stem>.csv``."""
    target_stem.parent.mkdir(parents=True, exist_ok=True)
    markdown = target_stem.with_suffix(".md")
    markdown.write_text(f"# {title}\n\n" + to_markdown(table))
    comma = target_stem.with_suffix(".csv")
    with comma.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(table[0])
        writer.writerows(table[1])
    return markdown, comma


def write_tables(rows: Sequence[dict[str, Any]], folder: Path | str) -> dict[str, Path]:
    """All tables that the rows support, into ``folder``; returns ``{name: markdown path}``."""
    folder = Path(folder)
    written: dict[str, Path] = {}
    scenarios = {r["scenario"] for r in rows}
    random_suite = any(r.get("generator") for r in rows)
    titles = {
        "table_ii": "Table II: mean controller time per step [s]",
        "table_iii": "Table III: time to reach each goal [s]",
        "outcomes": "Outcomes per scenario and method",
        "random_suite": "Random suite: outcomes per density",
        "random_suite_summary": "Random suite: success rate per density",
    }
    wanted = {
        "table_ii": (table_ii, bool(scenarios & set(TABLE_II_LAYOUTS.values()))),
        "table_iii": (table_iii, bool(scenarios & set(TABLE_III_LAYOUTS))),
        "outcomes": (outcome_table, any(not r.get("generator") for r in rows)),
        "random_suite": (random_suite_table, random_suite),
        "random_suite_summary": (random_suite_summary, random_suite),
    }
    for name, (build, present) in wanted.items():
        if present:
            written[name] = write_table(build(rows), folder / name, titles[name])[0]
    return written
