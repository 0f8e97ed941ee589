"""Recorded scans with their sensor poses: one value type for every reader of real data.

A user replays their own robot through the perception (``zcbf-gym replay``) from a ROS bag
(:mod:`zcbf_gym.perception.rosbag`) or a CARMEN log (:mod:`zcbf_gym.perception.carmen`);
both readers yield :class:`RecordedScan` values, and :func:`read_recording` picks the
reader from the file name.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.common.validation import check_reals, check_typed_fields


@dataclass(frozen=True, eq=False)
class RecordedScan:
    """One recorded LiDAR sweep.

    Args:
        stamp: acquisition time of the first beam [s], as the recording gives it.
        frame_id: the sensor's frame (``header.frame_id`` of a bag; ``"laser"`` for CARMEN).
        scan: the sweep, in the sensor frame.
        pose: sensor pose ``(x [m], y [m], theta [rad])`` in the world frame at ``stamp``,
            shape (3,), or ``None`` where the recording has no pose for it (a bag without
            /tf or odometry, or a stamp outside the recorded transforms).
    """

    stamp: float
    frame_id: str
    scan: LaserScan
    pose: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        check_typed_fields(self, {})
        if self.pose is not None:
            pose = np.array(check_reals("RecordedScan", "pose", self.pose, 3), dtype=np.float64)
            pose.flags.writeable = False
            object.__setattr__(self, "pose", pose)


CARMEN_SUFFIXES = (".log", ".log.gz", ".clf", ".clf.gz")


def read_recording(path: str | Path, **options: Any) -> Iterator[RecordedScan]:
    """Yield the scans of a ROS bag (``.bag`` file or ROS 2 bag folder) or a CARMEN log.

    ``options`` go to :func:`zcbf_gym.perception.rosbag.read_scans` or
    :func:`zcbf_gym.perception.carmen.read_carmen_log`.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ValueError: the file is neither a bag nor a CARMEN log (by its name).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no recording at {path}")
    name = path.name.lower()
    if any(name.endswith(suffix) for suffix in CARMEN_SUFFIXES):
        from zcbf_gym.perception.carmen import read_carmen_log

        return read_carmen_log(path, **options)
    if name.endswith((".bag", ".db3", ".mcap")) or path.is_dir():
        from zcbf_gym.perception.rosbag import read_scans

        return read_scans(path, **options)
    raise ValueError(
        f"{path}: not a recording this package reads (a ROS bag .bag, a ROS 2 bag folder, "
        f"or a CARMEN log {', '.join(CARMEN_SUFFIXES)})"
    )
