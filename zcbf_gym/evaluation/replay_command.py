"""``zcbf-gym replay``: a real recording through the perception, figures and a summary.

``zcbf-gym replay ../shared/data/carmen/aces-corrected.log.gz --out replay/`` runs every
scan of a ROS bag or CARMEN log through the perception at its recorded sensor pose and
writes ``scans.csv``, ``summary.json``, ``tracks.png`` and ``tracks.gif`` (tracked
ellipses, green static and red dynamic, over the scan points; see
:mod:`zcbf_gym.evaluation.replay`). ``--command 0.2,0`` filters that constant nominal
command with the safety filter as well.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any


def _command(text: str) -> tuple[float, float]:
    try:
        v, w = (float(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"a command is 'V,W' like '0.2,0', got {text!r}") from None
    if not (math.isfinite(v) and math.isfinite(w)):
        raise argparse.ArgumentTypeError(f"a command must be finite, got {text!r}")
    return v, w


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an int >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an int >= 1, got {text!r}")
    return value


def add_replay_parser(commands: Any) -> None:
    """Add the ``replay`` sub-command to the ``zcbf-gym`` parser."""
    from zcbf_gym.perception.config import BACKENDS

    replay = commands.add_parser(
        "replay", help="run a recorded bag or CARMEN log through the perception"
    )
    replay.add_argument("recording", help="a ROS .bag (or ROS 2 bag folder) or a CARMEN log")
    replay.add_argument("--out", default="replay", help="output directory (created)")
    replay.add_argument("--topic", default="/scan", help="LaserScan topic of a bag")
    replay.add_argument("--world-frame", default="odom", help="world frame of a bag's /tf")
    replay.add_argument("--max-scans", type=_positive, default=None, help="stop after N scans")
    replay.add_argument(
        "--command", type=_command, default=None, help="filter this nominal 'V,W' [m/s, rad/s]"
    )
    replay.add_argument("--robot", default="turtlebot3_burger", help="robot preset (--command)")
    replay.add_argument("--backend", choices=BACKENDS, default="numba", help="perception backend")
    replay.add_argument("--no-figures", action="store_true", help="write no PNG or GIF")
    replay.set_defaults(handler=run_replay, parser=replay)


def run_replay(args: argparse.Namespace) -> int:
    """Handler of ``zcbf-gym replay``; bad input exits 2 with the usage and one line."""
    from zcbf_gym.common import ROBOT_PRESETS
    from zcbf_gym.evaluation.command import check_out, fail
    from zcbf_gym.evaluation.replay import replay

    path = Path(args.recording)
    if args.robot not in ROBOT_PRESETS:
        fail(args, f"--robot must be one of {sorted(ROBOT_PRESETS)}, got {args.robot!r}")
    if not path.exists():
        fail(args, f"no recording at {str(path)!r}")
    check_out(args, args.out)
    options: dict[str, Any] = {}
    if not path.name.lower().endswith((".log", ".log.gz", ".clf", ".clf.gz")):
        options = {"topic": args.topic, "world_frame": args.world_frame}
    try:
        report = replay(
            path,
            args.out,
            backend=args.backend,
            robot=ROBOT_PRESETS[args.robot],
            command=args.command,
            max_scans=args.max_scans,
            figures=not args.no_figures,
            reader_options=options,
        )
    except (ValueError, ImportError, OSError) as error:
        fail(args, str(error))
    sys.stdout.write(json.dumps(report.summary, indent=2) + "\n")
    return 0
