"""The layout of the navigation observation, shared by the env and by policies.

The env encodes with it and policies decode with it, so a policy never imports the
simulator (a ROS node can build the same vector from a real scan and odometry).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zcbf_gym.common.validation import (
    POSITIVE,
    check_typed_fields,
)


@dataclass(frozen=True)
class ObservationLayout:
    """``obs = [scan (num_beams), goal (2), velocity (2)]``, float32, all in ``[-1, 1]``.

    - ``scan[i] = min(range_i, range_max) / range_max`` in ``[0, 1]``; a beam without a
      valid return (``inf``, ``NaN``, below ``range_min``) reads 1.0 (free).
    - ``goal = (dx, dy) / goal_range`` clipped to ``[-1, 1]``: the current goal in the
      robot frame (x forward, y left) [m], scaled by ``goal_range`` [m]. Clipping keeps
      the direction only approximately for far goals; raise ``goal_range`` if it matters.
    - ``velocity = (v / v_max, w / w_max)``: the last executed input.

    Args:
        num_beams: LiDAR beams per scan (> 0).
        range_max: LiDAR range used to normalize the scan [m] (> 0).
        goal_range: distance that maps to 1.0 in the goal field [m] (> 0).
        v_max: speed that maps to 1.0 [m/s] (> 0).
        w_max: turn rate that maps to 1.0 [rad/s] (> 0).
    """

    num_beams: int
    range_max: float
    goal_range: float
    v_max: float
    w_max: float

    def __post_init__(self) -> None:
        positive = ("range_max", "goal_range", "v_max", "w_max")
        check_typed_fields(self, {"num_beams": {"low": 1}, **dict.fromkeys(positive, POSITIVE)})

    @property
    def size(self) -> int:
        return int(self.num_beams) + 4

    @property
    def scan_slice(self) -> slice:
        return slice(0, int(self.num_beams))

    @property
    def goal_slice(self) -> slice:
        return slice(int(self.num_beams), int(self.num_beams) + 2)

    @property
    def velocity_slice(self) -> slice:
        return slice(int(self.num_beams) + 2, int(self.num_beams) + 4)

    def low(self) -> np.ndarray:
        low = -np.ones(self.size, dtype=np.float32)
        low[self.scan_slice] = 0.0
        return low

    def high(self) -> np.ndarray:
        return np.ones(self.size, dtype=np.float32)

    def encode(
        self,
        ranges: np.ndarray,
        range_min: float,
        goal_in_robot_frame: np.ndarray,
        velocity: np.ndarray,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """Build the observation vector (a fresh float32 array unless ``out`` is given)."""
        obs = np.empty(self.size, dtype=np.float32) if out is None else out
        scan = obs[self.scan_slice]
        # Divide everything, then overwrite the invalid beams: a masked divide into an
        # uninitialised buffer would read whatever bytes were there (even signalling NaNs).
        # inf and NaN divide and compare quietly, so no errstate (it costs ~1.5 us).
        np.divide(ranges, self.range_max, out=scan, casting="unsafe")
        scan[~((ranges >= range_min) & (ranges <= self.range_max))] = 1.0
        # Python floats and one slice assignment: numpy scalar arithmetic costs ~1 us a term.
        gx, gy = (float(value) / self.goal_range for value in goal_in_robot_frame)
        v, w = (float(value) for value in velocity)
        v, w = v / self.v_max, w / self.w_max
        obs[self.num_beams :] = (
            min(1.0, max(-1.0, gx)),
            min(1.0, max(-1.0, gy)),
            min(1.0, max(-1.0, v)),
            min(1.0, max(-1.0, w)),
        )
        return obs

    def decode_goal(self, obs: np.ndarray) -> np.ndarray:
        """Goal in the robot frame [m] (float64), from one observation or a batch."""
        return np.asarray(obs, dtype=np.float64)[..., self.goal_slice] * self.goal_range

    def decode_velocity(self, obs: np.ndarray) -> np.ndarray:
        """Last executed ``(v [m/s], w [rad/s])`` from one observation or a batch."""
        scale = np.array([self.v_max, self.w_max])
        return np.asarray(obs, dtype=np.float64)[..., self.velocity_slice] * scale

    def decode_ranges(self, obs: np.ndarray) -> np.ndarray:
        """Ranges [m] from the scan field (1.0 decodes as ``+inf``, no return)."""
        scan = np.asarray(obs, dtype=np.float64)[..., self.scan_slice]
        return np.where(scan >= 1.0, np.inf, scan * self.range_max)
