"""Recorded scans with their sensor poses: one value type for every reader of real data.

A user replays their own robot through the perception (``zcbf-gym replay``) from a ROS bag
(:mod:`zcbf_gym.perception.rosbag`) or a CARMEN log (:mod:`zcbf_gym.perception.carmen`);
both readers yield :class:`RecordedScan` values, and
:func:`zcbf_gym.perception.readers.read_recording` picks the reader from the file name.
"""

from __future__ import annotations

from dataclasses import dataclass, field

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
