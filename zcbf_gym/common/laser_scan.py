"""A ``sensor_msgs/LaserScan`` value type, independent of ROS and of the simulator."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from zcbf_gym.common.validation import check_real


@dataclass(frozen=True, eq=False)
class LaserScan:
    """One planar LiDAR sweep, following ROS ``sensor_msgs/LaserScan`` (REP 117).

    Beam ``i`` points at ``angle_min + i * angle_increment`` [rad] in the sensor frame
    (x forward, y left, counter-clockwise positive). ``ranges[i]`` is the distance [m] to
    the first return, ``+inf`` where nothing was hit within ``range_max``, ``-inf`` where
    the target was too close, and ``NaN`` for an erroneous reading (a dropout). As ROS
    specifies, consumers drop every reading that is non-finite or outside
    ``[range_min, range_max]``; :meth:`valid_mask` tells which remain.

    Args:
        angle_min: angle of the first beam [rad].
        angle_increment: angle between consecutive beams [rad]; non-zero (negative for a
            clockwise scanner).
        range_min: smallest valid range [m], >= 0.
        range_max: largest valid range [m], > ``range_min``.
        ranges: 1-D array of ranges [m]; copied to a read-only float64 array.
        time_increment: time between consecutive beams [s], >= 0 (ROS: the beams of one
            sweep are taken one after the other; the message stamp is beam 0's time).
            0 (the default): all beams at the same instant.
        scan_time: time between two scans [s], >= 0; 0 when unknown.
    """

    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    ranges: np.ndarray = field(repr=False)
    time_increment: float = 0.0
    scan_time: float = 0.0

    def __post_init__(self) -> None:
        try:
            ranges = np.array(self.ranges, dtype=np.float64)
        except OverflowError:  # a Python int beyond the float range
            raise ValueError(
                "LaserScan.ranges must be float64 numbers, got an int too large"
            ) from None
        if ranges.ndim != 1:
            raise ValueError(f"LaserScan.ranges must be 1-D, got shape {ranges.shape}")
        ranges.flags.writeable = False
        object.__setattr__(self, "ranges", ranges)
        # Direct calls, no table: a scan is built every control step.
        set_ = object.__setattr__
        set_(self, "angle_min", check_real("LaserScan", "angle_min", self.angle_min))
        increment = check_real("LaserScan", "angle_increment", self.angle_increment)
        if increment == 0.0:
            raise ValueError("LaserScan.angle_increment must be non-zero")
        set_(self, "angle_increment", increment)
        set_(self, "range_min", check_real("LaserScan", "range_min", self.range_min, low=0.0))
        range_max = check_real(
            "LaserScan", "range_max", self.range_max, low=self.range_min, low_inclusive=False
        )
        set_(self, "range_max", range_max)
        if self.time_increment != 0.0 or self.scan_time != 0.0:
            for name in ("time_increment", "scan_time"):
                set_(self, name, check_real("LaserScan", name, getattr(self, name), low=0.0))

    @property
    def num_beams(self) -> int:
        """Number of beams in the sweep."""
        return int(self.ranges.shape[0])

    @property
    def angles(self) -> np.ndarray:
        """Beam angles [rad] in the sensor frame, shape ``(num_beams,)``."""
        return self.angle_min + self.angle_increment * np.arange(self.num_beams)

    def valid_mask(self) -> np.ndarray:
        """Boolean mask of the readings ROS consumers keep (finite, within range limits)."""
        with np.errstate(invalid="ignore"):
            return (self.ranges >= self.range_min) & (self.ranges <= self.range_max)

    def to_points(self, pose: np.ndarray | tuple[float, float, float] | None = None) -> np.ndarray:
        """Cartesian end points of the valid readings, shape ``(n_valid, 2)`` [m].

        Args:
            pose: sensor pose ``(x [m], y [m], theta [rad])`` in the world frame. ``None``
                returns the points in the sensor frame.
        """
        mask = self.valid_mask()
        r = self.ranges[mask]
        phi = self.angles[mask]
        if pose is None:
            return np.column_stack((r * np.cos(phi), r * np.sin(phi)))
        x, y, theta = (float(v) for v in pose)
        phi = phi + theta
        return np.column_stack((x + r * np.cos(phi), y + r * np.sin(phi)))
