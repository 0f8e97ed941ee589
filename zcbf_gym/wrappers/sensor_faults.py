"""SensorFaultWrapper: inject LiDAR and odometry faults, to test a filter's robustness.

Place it BELOW :class:`~zcbf_gym.wrappers.safety_filter.SafetyFilterWrapper` (which reads
``scan``, ``scan_time`` and ``odometry_pose`` through the wrapper chain)::

    env = SafetyFilterWrapper(SensorFaultWrapper(gym.make(...), faults))

The simulation itself is untouched: only what the filter is told about it changes.
"""

from __future__ import annotations

from collections import deque
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.common.validation import (
    check_choice,
    check_instance,
    check_real,
    check_reals,
    check_sequence,
)

FAULT_KINDS = ("freeze", "drop", "delay", "odometry-jump")


class SensorFault(NamedTuple):
    """One fault, active from ``start`` [s] (simulated time) for ``duration`` [s].

    Kinds (:data:`FAULT_KINDS`):

    - ``"freeze"``: the scan of the fault's start is delivered again, with its stamp.
    - ``"drop"``: a dropout: every reading ``NaN``, stamped now.
    - ``"delay"``: the scan of ``magnitude[0]`` [s] ago, with its stamp.
    - ``"odometry-jump"``: at ``start`` the odometry frame jumps by ``magnitude = (distance
      [m], angle [rad])``: the pose moves ``distance`` along the heading and turns by
      ``angle``, and the odometry stays in that shifted frame (a rigid transform, as after
      a relocalization or wheel slip; ``duration`` is ignored).
    """

    kind: str
    start: float
    duration: float = 1.0
    magnitude: tuple[float, float] = (0.0, 0.0)

    def active(self, time: float) -> bool:
        return self.start - 1e-9 <= time < self.start + self.duration - 1e-9


def _check_fault(name: str, fault: object) -> None:
    check_instance("SensorFaultWrapper", name, fault, SensorFault)
    assert isinstance(fault, SensorFault)
    check_choice(f"SensorFaultWrapper.{name}", "kind", fault.kind, FAULT_KINDS)
    check_real(f"SensorFaultWrapper.{name}", "start", fault.start)
    check_real(
        f"SensorFaultWrapper.{name}", "duration", fault.duration, low=0.0, low_inclusive=False
    )
    check_reals(f"SensorFaultWrapper.{name}", "magnitude", fault.magnitude, 2)


class SensorFaultWrapper(gym.Wrapper):
    """Deliver faulty ``scan`` / ``scan_time`` / ``odometry_pose`` on a fault schedule.

    Args:
        env: a zcbf_gym navigation env (its ``unwrapped`` has ``scan``, ``odometry_pose``,
            ``sim_time``).
        faults: the schedule (faults may overlap; odometry offsets add up).
        history: seconds of scans kept for ``"delay"`` faults [s] (> 0).
    """

    def __init__(self, env: gym.Env, faults: tuple[SensorFault, ...], history: float = 5.0):
        super().__init__(env)
        faults = check_sequence("SensorFaultWrapper", "faults", faults)
        for i, fault in enumerate(faults):
            _check_fault(f"faults[{i}]", fault)
        history = check_real("SensorFaultWrapper", "history", history, low=0.0, low_inclusive=False)
        self.faults, self._history_time = faults, history
        self._scans: deque[tuple[float, LaserScan]] = deque()
        self._frozen: dict[int, tuple[float, LaserScan]] = {}
        self._jump_origins: dict[int, np.ndarray] = {}  # true odometry pose at each jump

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        result = self.env.reset(**kwargs)
        self._scans.clear()
        self._frozen.clear()
        self._jump_origins.clear()
        self._record()
        return result

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        result = self.env.step(action)
        self._record()
        return result

    def _record(self) -> None:
        base = self.env.unwrapped
        now = base.sim_time
        self._scans.append((now, base.scan))
        for index, fault in enumerate(self.faults):
            if fault.kind == "odometry-jump" and now >= fault.start - 1e-9:
                self._jump_origins.setdefault(index, base.odometry_pose)
        while self._scans and self._scans[0][0] < now - self._history_time:
            self._scans.popleft()

    def _delivered(self) -> tuple[float, LaserScan]:
        now, scan = self._scans[-1]
        for index, fault in enumerate(self.faults):
            if not fault.active(now):
                continue
            if fault.kind == "freeze":
                return self._frozen.setdefault(index, (now, scan))
            if fault.kind == "drop":
                ranges = np.full(scan.num_beams, np.nan)
                dropped = LaserScan(
                    scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max, ranges
                )
                return now, dropped
            if fault.kind == "delay":
                older = [entry for entry in self._scans if entry[0] <= now - fault.magnitude[0]]
                return older[-1] if older else self._scans[0]
        return now, scan

    @property
    def scan(self) -> LaserScan:
        """The scan the robot's driver delivers now (faulty while a scan fault is active)."""
        return self._delivered()[1]

    @property
    def scan_time(self) -> float:
        """The delivered scan's acquisition time [s] (its stamp)."""
        return self._delivered()[0]

    @property
    def odometry_pose(self) -> np.ndarray:
        """The odometry pose plus the offsets of the jumps so far, a fresh array."""
        pose = self.env.unwrapped.odometry_pose
        for index, origin in self._jump_origins.items():
            distance, angle = self.faults[index].magnitude
            cos, sin = np.cos(angle), np.sin(angle)
            dx, dy = pose[0] - origin[0], pose[1] - origin[1]
            pose[0] = origin[0] + distance * np.cos(origin[2]) + cos * dx - sin * dy
            pose[1] = origin[1] + distance * np.sin(origin[2]) + sin * dx + cos * dy
            pose[2] = np.arctan2(np.sin(pose[2] + angle), np.cos(pose[2] + angle))
        return pose
