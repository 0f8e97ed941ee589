"""Read CARMEN laser logs (``FLASER`` lines), as the Radish data sets distribute them.

A laser line is ``FLASER n r_1 ... r_n x y theta odom_x odom_y odom_theta ipc_timestamp
hostname logger_timestamp`` (ranges [m], angles [rad], times [s]); ``x y theta`` is the
laser pose in the world frame (SLAM-corrected in the ``*-corrected`` logs), ``odom_*`` the
raw odometry. Every other line (``ODOM``, ``PARAM``, ``NEFF``, comments) is skipped.

What the logs leave open, and what this reader decides:

- Beam angles: not stated. The scanners of these logs (SICK LMS) sweep 180 deg in front,
  first beam to the right, so beam ``i`` points at ``-pi/2 + i pi / n``. Checked on the
  shared logs: under the given poses, consecutive scans overlap best with this spacing
  (median nearest-neighbour distance 1.53 cm on freiburg-079, against 1.54 cm for
  ``pi / (n - 1)``).
- No-return readings: the logs give no range_max; a SICK reports its largest code (50.0 m
  in aces, 81.91 m in freiburg-079) for "no return". The scans get ``range_max`` (default
  40 m, below both codes), so such readings are out of range and dropped as ROS drops
  them (counted by the perception as ``n_out_of_range``, not silently).
- Timestamps stepping backwards (the logger's clock): such a line is skipped with a
  warning that counts them, since the perception needs non-decreasing time.
"""

from __future__ import annotations

import gzip
import logging
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.common.validation import check_choice, check_real
from zcbf_gym.perception.recording import RecordedScan

logger = logging.getLogger(__name__)

POSE_SOURCES = ("laser", "odometry")
DEFAULT_RANGE_MAX = 40.0


def read_carmen_log(
    path: str | Path,
    *,
    range_max: float = DEFAULT_RANGE_MAX,
    range_min: float = 0.0,
    pose_source: str = "laser",
    timestamp: str = "logger",
) -> Iterator[RecordedScan]:
    """Yield every ``FLASER`` scan of a CARMEN log (plain text or ``.gz``) in file order.

    Args:
        path: the log file.
        range_max: readings above this [m] count as "no return" (> ``range_min``).
        range_min: readings below this [m] are invalid (>= 0).
        pose_source: ``"laser"`` (the line's ``x y theta``, the corrected pose in corrected
            logs) or ``"odometry"`` (``odom_x odom_y odom_theta``).
        timestamp: ``"logger"`` (the last field) or ``"ipc"``.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        TypeError: an argument of the wrong kind (a string where a number is needed).
        ValueError: bad argument values, or a malformed ``FLASER`` line (its line number
            named).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no CARMEN log at {path}")
    check_choice("", "pose_source", pose_source, POSE_SOURCES)
    check_choice("", "timestamp", timestamp, ("logger", "ipc"))
    range_min = check_real("", "range_min", range_min, low=0.0)
    range_max = check_real("", "range_max", range_max, low=range_min, low_inclusive=False)
    pose_offset = 0 if pose_source == "laser" else 3
    stamp_offset = 8 if timestamp == "logger" else 6
    opener = gzip.open if path.name.endswith(".gz") else open
    last = -math.inf
    skipped = 0
    with opener(path, "rt", encoding="ascii", errors="replace") as lines:
        for number, line in enumerate(lines, start=1):
            if not line.startswith("FLASER "):
                continue
            ranges, pose, stamp = _parse(line, number, path, pose_offset, stamp_offset)
            if stamp < last:
                skipped += 1
                continue
            last = stamp
            n = ranges.shape[0]
            scan = LaserScan(-math.pi / 2, math.pi / n, range_min, range_max, ranges)
            yield RecordedScan(stamp=stamp, frame_id="laser", scan=scan, pose=pose)
    if skipped:
        logger.warning("%s: skipped %d FLASER lines whose time stepped backwards", path, skipped)


def _parse(
    line: str, number: int, path: Path, pose_offset: int, stamp_offset: int
) -> tuple[np.ndarray, np.ndarray, float]:
    fields = line.split()
    try:
        n = int(fields[1])
        ranges = np.array(fields[2 : 2 + n], dtype=np.float64)
        rest = fields[2 + n :]
        pose = np.array(rest[pose_offset : pose_offset + 3], dtype=np.float64)
        stamp = float(rest[stamp_offset])
    except (IndexError, ValueError) as error:
        raise ValueError(f"{path}:{number}: malformed FLASER line ({error})") from None
    if n < 1 or ranges.shape[0] != n or pose.shape != (3,):
        raise ValueError(f"{path}:{number}: malformed FLASER line (expected {n} ranges)")
    if not (np.isfinite(pose).all() and math.isfinite(stamp)):
        raise ValueError(f"{path}:{number}: FLASER line with a non-finite pose or time")
    return ranges, pose, stamp
