"""Wheel-odometry drift: the pose estimate a real robot has, integrated from noisy increments.

The world moves the robot along its true path; the safety filter only sees
``NavigationEnv.odometry_pose``. With :data:`ODOMETRY_PRESETS` ``"exact"`` (the default)
that is the true pose. Otherwise :class:`Odometry` integrates every control period's true
motion with random errors (the random-walk wheel-odometry model of Thrun, Burgard & Fox,
*Probabilistic Robotics*, ch. 5.4, and of the UMBmark literature): over a step that
travels ``d`` [m] and turns ``|dth|`` [rad],

- the distance travelled gets an error of variance ``translation_noise**2 * d``,
- the heading gets an error of variance ``heading_noise_per_rotation**2 * |dth|
  + heading_noise_per_distance**2 * d``,

independent from step to step. Variances proportional to the path make the statistics of
the drift independent of ``control_period``: after driving ``D`` metres straight ahead the
distance error has the standard deviation ``translation_noise * sqrt(D)``, after turning
``Phi`` radians on the spot the heading error ``heading_noise_per_rotation * sqrt(Phi)``.
The heading error then bends every later step, so the position drifts sideways too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from zcbf_gym.common.validation import NON_NEGATIVE, check_typed_fields


@dataclass(frozen=True)
class OdometryConfig:
    """Random-walk errors of wheel odometry (all finite and >= 0; all 0: exact odometry).

    Args:
        translation_noise: standard deviation of the distance error after 1 m of travel
            [m / sqrt(m)] (variance grows linearly with the distance).
        heading_noise_per_rotation: standard deviation of the heading error after turning
            1 rad [rad / sqrt(rad)].
        heading_noise_per_distance: standard deviation of the heading error after 1 m of
            travel [rad / sqrt(m)] (wheel slip and unequal wheel radii while driving).
    """

    translation_noise: float = 0.0
    heading_noise_per_rotation: float = 0.0
    heading_noise_per_distance: float = 0.0

    def __post_init__(self) -> None:
        check_typed_fields(self, {item.name: NON_NEGATIVE for item in fields(self)})

    @property
    def exact(self) -> bool:
        """Whether the odometry has no error at all (the pose is the true pose)."""
        return (
            self.translation_noise == 0.0
            and self.heading_noise_per_rotation == 0.0
            and self.heading_noise_per_distance == 0.0
        )


ODOMETRY_PRESETS: dict[str, OdometryConfig] = {
    "exact": OdometryConfig(),
    # Order of magnitude of a calibrated indoor differential drive on a hard floor: about
    # 3 cm after 1 m and 10 cm after 10 m along the path (~1-3 %), 3 deg of heading per
    # full turn and 1 deg per metre. Illustrative values, not a calibration of one robot:
    # uncalibrated bases (UMBmark, Borenstein & Feng 1996) drift several times more.
    "wheel": OdometryConfig(
        translation_noise=0.03,
        heading_noise_per_rotation=0.02,
        heading_noise_per_distance=0.017,
    ),
}
"""Named odometry models, usable as ``NavigationEnv(odometry="wheel")``."""


class Odometry:
    """The odometry pose of one episode: true motion integrated with random errors.

    Args:
        config: the error model.
        start: the true start pose ``(x [m], y [m], theta [rad])``, where odometry starts.
        rng: generator of the errors (the env's seeded one).
    """

    def __init__(self, config: OdometryConfig, start: np.ndarray, rng: np.random.Generator):
        self.config = config
        self.rng = rng
        self._true = np.array(start, dtype=np.float64)
        self._pose = self._true.copy()
        self.distance = 0.0
        """Path length travelled since the start [m] (sum of the step chords)."""
        self.rotation = 0.0
        """Rotation turned since the start [rad] (sum of ``|dth|``)."""

    @property
    def pose(self) -> np.ndarray:
        """Odometry pose ``(x [m], y [m], theta [rad])``, theta wrapped, a fresh array."""
        pose = self._pose.copy()
        pose[2] = math.remainder(pose[2], 2.0 * math.pi)
        return pose

    def update(self, true_pose: np.ndarray, true_heading: float) -> None:
        """Integrate the true motion from the previous pose to ``true_pose``.

        Args:
            true_pose: the robot's true pose now (x, y [m]).
            true_heading: its unwrapped true heading [rad] (the turn is the difference of
                unwrapped headings, so a step across +-pi is not a full turn).
        """
        x0, y0, th0 = self._true.tolist()
        x1, y1 = float(true_pose[0]), float(true_pose[1])
        dx, dy, dth = x1 - x0, y1 - y0, true_heading - th0
        self._true[:] = (x1, y1, true_heading)
        c, s = math.cos(th0), math.sin(th0)
        forward, lateral = c * dx + s * dy, c * dy - s * dx  # in the true start frame
        d = math.hypot(dx, dy)
        cfg = self.config
        e_d, e_th = self.rng.standard_normal(2).tolist()
        scale = 1.0 + cfg.translation_noise * e_d / math.sqrt(d) if d > 0.0 else 1.0
        heading_std = math.sqrt(
            cfg.heading_noise_per_rotation**2 * abs(dth) + cfg.heading_noise_per_distance**2 * d
        )
        x, y, th = self._pose.tolist()
        c, s = math.cos(th), math.sin(th)
        forward, lateral = scale * forward, scale * lateral
        self._pose[:] = (
            x + c * forward - s * lateral,
            y + s * forward + c * lateral,
            th + dth + heading_std * e_th,
        )
        self.distance += d
        self.rotation += abs(dth)
