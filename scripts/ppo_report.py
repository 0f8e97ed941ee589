"""Summarize PPO runs with and without the safety filter as one Markdown table.

Reads the runs written by ``zcbf-gym train --out <runs>/ppo-<filter>-s<seed>`` and their
evaluations written by ``zcbf-gym evaluate --suite random --policy
<runs>/ppo-<filter>-s<seed>/model.zip --out <results>/<filter>-s<seed>`` (the commands are in
README.md, section "Safe RL"), and prints, per trained filter and seed: the collisions
during training (static or wall / moving), the training success rate, throughput, and for
each evaluation method the success rate, collision rate and mean time to the goal over the
evaluation episodes. Nothing is measured here: every figure comes from those files.

    python scripts/ppo_report.py [--runs runs] [--results results/ppo]
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import numpy as np

RUN_NAME = re.compile(r"ppo-(?P<filter>.+)-s(?P<seed>\d+)$")


def training_rows(runs: Path) -> list[dict]:
    """One row per finished run folder (``training.json`` present)."""
    rows = []
    for folder in sorted(runs.iterdir()):
        match = RUN_NAME.match(folder.name)
        summary = folder / "training.json"
        if not match or not summary.is_file():
            continue
        data = json.loads(summary.read_text())
        rows.append({"filter": match["filter"], "seed": int(match["seed"]), **data})
    return rows


def evaluation_cells(index_file: Path) -> dict[str, str]:
    """``method -> "success % / collision % / time [s] (n)"`` of one evaluation folder."""
    cells = {}
    rows = json.loads(index_file.read_text())
    for method in sorted({row["method"] for row in rows}):
        episodes = [row for row in rows if row["method"] == method]
        success = np.mean([bool(row["success"]) for row in episodes])
        collided = np.mean([row["collisions"] > 0 for row in episodes])
        times = [row["time"] for row in episodes if row["success"]]
        time = f"{np.mean(times):.1f}" if times else "-"
        cells[method] = f"{100 * success:.0f} % / {100 * collided:.0f} % / {time} s"
        cells[method] += f" ({len(episodes)})"
    return cells


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, default=Path("runs"))
    parser.add_argument("--results", type=Path, default=Path("results/ppo"))
    args = parser.parse_args()
    header = ["trained with", "seed", "steps", "training collisions static+wall / moving",
              "training success rate", "training steps/s",
              "evaluated unfiltered: success / collision / time to goal (episodes)",
              "evaluated with cbf-zone"]  # fmt: skip
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for run in training_rows(args.runs):
        counters, throughput = run["counters"], run["throughput"]
        index = args.results / f"{run['filter']}-s{run['seed']}" / "index.json"
        cells = evaluation_cells(index) if index.is_file() else {}
        lines.append(
            "| "
            + " | ".join(
                [
                    run["filter"],
                    str(run["seed"]),
                    str(run["timesteps"]),
                    f"{counters['collisions_static_or_wall']} / {counters['collisions_moving']}",
                    f"{counters['success_rate']:.2f}",
                    f"{throughput['steps_per_s']:.0f}",
                    cells.get("none", "-"),
                    cells.get("cbf-zone", "-"),
                ]
            )
            + " |"
        )
    print("\n".join(lines))


if __name__ == "__main__":
    main()
