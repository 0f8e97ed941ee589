"""Sensor faults the safety filter detects: stale scans and odometry jumps.

A ROS node calls the filter once per control step, whatever the sensors did since the last
call. :class:`SensorMonitor` tells, per call, whether the scan is new (the perception takes
it), how old the newest scan behind the tracks is, and whether the pose jumped:

- stale scan: ``None`` (none arrived), the very object given before (a node passing its
  last message again), a stamp ``scan_time`` not newer than the last fresh scan's (a
  repeated or out-of-order message), or every reading ``NaN`` (a dropout; ``+inf`` means
  "nothing hit" and is valid). The perception is not updated with it: the same ranges at a
  new time would tell the tracker that moving obstacles stopped.
- scan age: ``time - scan_time`` of the newest fresh scan [s] (``inf`` before the first).
  A late scan is fresh but old.
- odometry jump: the pose moved farther (or turned more) than the input set allows in the
  elapsed time, plus the ``max_pose_jump`` margin.

What the filter does about them is documented in :mod:`zcbf_gym.control.filter`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.perception.types import PerceptionResult


class SensorCheck(NamedTuple):
    """The verdict on one call's sensor data.

    Attributes:
        fresh: the scan is new; the perception should take it.
        scan_age: age of the newest fresh scan at this call [s] (``inf`` before the first).
        pose_jump: the odometry pose jumped since the previous call.
    """

    fresh: bool
    scan_age: float
    pose_jump: bool


class SensorMonitor:
    """Tracks the last fresh scan and the last pose (see the module docstring).

    Args:
        v_max: largest speed of the input set [m/s] (>= 0).
        w_max: largest turn rate of the input set [rad/s] (>= 0).
        max_pose_jump: margin ``(distance [m], angle [rad])`` beyond the reachable motion.
    """

    def __init__(self, v_max: float, w_max: float, max_pose_jump: tuple[float, float]) -> None:
        self._v_max, self._w_max = float(v_max), float(w_max)
        self._jump_distance, self._jump_angle = (float(j) for j in max_pose_jump)
        self.reset()

    def reset(self) -> None:
        """Forget the last scan and pose (episode start)."""
        self._last_scan: LaserScan | None = None
        self._last_scan_time = -math.inf
        self._last_pose: np.ndarray | None = None
        self._last_time = 0.0

    def check(
        self, scan: LaserScan | None, scan_time: float, pose: np.ndarray, time: float
    ) -> SensorCheck:
        """Judge one call's scan (acquired at ``scan_time`` [s]) and pose at ``time`` [s]."""
        jumped = self._jumped(pose, time)
        self._last_pose, self._last_time = pose.copy(), time
        fresh = (
            scan is not None
            and scan is not self._last_scan
            and scan_time > self._last_scan_time
            and not bool(np.isnan(scan.ranges).all())
        )
        if fresh:
            self._last_scan, self._last_scan_time = scan, scan_time
        return SensorCheck(fresh, time - self._last_scan_time, jumped)

    def _jumped(self, pose: np.ndarray, time: float) -> bool:
        if self._last_pose is None:
            return False
        elapsed = time - self._last_time
        step = pose - self._last_pose
        distance = math.hypot(step[0], step[1])
        angle = abs(math.remainder(step[2], 2 * math.pi))
        return (
            distance > self._v_max * elapsed + self._jump_distance
            or angle > self._w_max * elapsed + self._jump_angle
        )


def tracks_at(tracks: PerceptionResult, time: float) -> PerceptionResult:
    """``tracks`` predicted to ``time`` [s]: dynamic tracks moved at their velocity."""
    elapsed = time - tracks.time
    velocity = np.where(tracks.is_dynamic[:, None], tracks.velocities, 0.0)
    return dataclasses.replace(tracks, centers=tracks.centers + elapsed * velocity, time=time)
