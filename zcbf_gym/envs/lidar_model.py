"""The LiDAR's sensor model: beam layout, range limits, noise and dropouts.

:class:`LidarConfig` says what the sensor is; :class:`ScanOutput` turns first-hit distances
from either ray caster (:mod:`zcbf_gym.envs.lidar`) into a ROS-convention
:class:`~zcbf_gym.common.LaserScan`: ``+inf`` when nothing is hit within ``range_max``,
``-inf`` when the hit is closer than ``range_min``, ``NaN`` for a dropout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from zcbf_gym.common import LaserScan
from zcbf_gym.common.validation import check_bool, check_choice, check_int, check_real
from zcbf_gym.envs.lidar_effects import (
    NO_MOUNT,
    RangeEffects,
    check_effect_fields,
    mounted_pose,
)
from zcbf_gym.envs.world import World

TWO_PI = 2.0 * math.pi
LIDAR_BACKENDS = ("numba", "numpy", "pymunk")
MAX_BEAMS = 10_000
"""Most beams per scan: 0.036 degrees apart over a full circle, finer than real 2-D LiDARs."""
MAX_RANGE = 100.0
"""Largest ``range_max`` [m]: beyond the 30-80 m of long-range planar scanners."""
MAX_NOISE_FRACTION = 0.1
"""Largest ``noise_std / range_max``: real range noise is ~1 % of the range or less."""


@dataclass(frozen=True)
class LidarConfig:
    """Beam layout, range limits and noise of the simulated LiDAR (default: LDS-01).

    Beam ``i`` points at ``angle_min + i * angle_increment`` [rad] in the sensor frame
    (the robot frame turned and shifted by ``mount``). A
    full circle (``fov = 2 pi``) spaces ``num_beams`` beams by ``fov / num_beams`` (no beam
    is repeated at ``2 pi``); a partial field of view puts the first and last beams on its
    edges, ``fov / (num_beams - 1)`` apart.

    The upper bounds are those of real planar LiDARs, with room to spare (an LDS-01 has
    360 beams and 3.5 m, a SICK or Hokuyo scanner up to a few thousand beams and 30-80 m,
    range noise of a few cm): larger values are typos, and ``num_beams=10**6`` would
    allocate and ray-cast a million beams per step.

    Args:
        num_beams: beams per scan, in ``[1, 10000]`` (:data:`MAX_BEAMS`).
        fov: angular field of view [rad], in ``(0, 2 pi]``.
        angle_min: angle of the first beam [rad], in ``[-2 pi, 2 pi]``; default ``0.0`` for a
            full circle (the LDS-01 convention) and ``-fov / 2`` (``+fov / 2`` if
            ``clockwise``) otherwise.
        range_min: smallest valid range [m], >= 0; closer hits read ``-inf``.
        range_max: largest range [m], in ``(range_min, 100]`` (:data:`MAX_RANGE`); farther
            targets read ``+inf``.
        noise_std: standard deviation of additive Gaussian range noise [m], in
            ``[0, 0.1 range_max]`` (:data:`MAX_NOISE_FRACTION`); noisy readings are clipped
            to ``[range_min, range_max]``.
        dropout_prob: probability in ``[0, 1]`` that a reading is replaced by ``NaN``.
        clockwise: scan clockwise (negative ``angle_increment``).
        backend: ``"numba"`` (the compiled ray cast, the default), ``"numpy"`` (the same
            cast in numpy array passes: the reference the kernel is tested against) or
            ``"pymunk"`` (one ``segment_query_first`` per beam: the same scan, slower still;
            for checks and benchmarks).
        noise_per_metre: range noise that grows with the range: the standard deviation is
            ``max(noise_std, noise_per_metre * r)`` [m] (datasheet form), >= 0.
        mixed_pixel_prob: probability in ``[0, 1]`` that a beam at a depth edge returns a
            range between the foreground and the background
            (:mod:`~zcbf_gym.envs.lidar_effects`).
        mixed_pixel_jump: range difference to a neighbour beam that makes a depth edge [m].
        time_increment: time between two beams [s], >= 0; > 0 skews the scan: each beam
            is cast from the pose at its own instant, the last one now.
        scan_time: time between two scans [s], >= 0 (reported in the scan; the sweep
            ``(num_beams - 1) * time_increment`` must fit in it). Only reported: the env
            takes one scan per control period, whatever the sensor's rate.
        mount: the laser's pose ``(x [m], y [m], yaw [rad])`` in the robot frame; the scan
            is in the sensor frame.

    The effects (noise, mixed pixels, dropouts, skew) are all off by default: the ideal
    sensor. :data:`~zcbf_gym.envs.sensor_presets.LIDAR_PRESETS` holds real sensors.
    """

    num_beams: int = 360
    fov: float = TWO_PI
    angle_min: float | None = None
    range_min: float = 0.12
    range_max: float = 3.5
    noise_std: float = 0.0
    dropout_prob: float = 0.0
    clockwise: bool = False
    backend: str = "numba"
    noise_per_metre: float = 0.0
    mixed_pixel_prob: float = 0.0
    mixed_pixel_jump: float = 0.1
    time_increment: float = 0.0
    scan_time: float = 0.0
    mount: tuple[float, float, float] = NO_MOUNT

    def __post_init__(self) -> None:
        owner, set_ = "LidarConfig", object.__setattr__
        check_choice(owner, "backend", self.backend, LIDAR_BACKENDS)
        set_(
            self, "num_beams", check_int(owner, "num_beams", self.num_beams, low=1, high=MAX_BEAMS)
        )
        # 2 pi itself, computed any way (360 degrees in radians), is a full circle.
        fov = check_real(
            owner,
            "fov",
            self.fov,
            low=0.0,
            high=TWO_PI + 1e-12,
            low_inclusive=False,
            range_text="in (0, 2 pi] [rad]",
        )
        set_(self, "fov", fov)
        set_(
            self,
            "range_min",
            check_real(owner, "range_min", self.range_min, low=0.0, range_text=">= 0 [m]"),
        )
        range_max = check_real(
            owner,
            "range_max",
            self.range_max,
            low=self.range_min,
            high=MAX_RANGE,
            low_inclusive=False,
            range_text=f"in (range_min, {MAX_RANGE}] = ({self.range_min}, {MAX_RANGE}] [m]",
        )
        set_(self, "range_max", range_max)
        limit = MAX_NOISE_FRACTION * self.range_max
        noise = check_real(
            owner,
            "noise_std",
            self.noise_std,
            low=0.0,
            high=limit,
            range_text=f"in [0, {MAX_NOISE_FRACTION} range_max] = [0, {limit:g}] [m]",
        )
        set_(self, "noise_std", noise)
        prob = check_real(owner, "dropout_prob", self.dropout_prob, low=0.0, high=1.0)
        set_(self, "dropout_prob", prob)
        set_(self, "clockwise", check_bool(owner, "clockwise", self.clockwise))
        if self.angle_min is None:
            default = (
                0.0 if self.full_circle else 0.5 * self.fov * (1.0 if self.clockwise else -1.0)
            )
            set_(self, "angle_min", default)
        else:
            # Past one turn either way the value is a unit mistake.
            angle = check_real(
                owner,
                "angle_min",
                self.angle_min,
                low=-TWO_PI,
                high=TWO_PI,
                range_text="in [-2 pi, 2 pi] [rad]",
            )
            set_(self, "angle_min", angle)
        check_effect_fields(self)

    @property
    def full_circle(self) -> bool:
        """Whether the beams cover the whole circle."""
        return abs(self.fov - TWO_PI) <= 1e-12

    @property
    def angle_increment(self) -> float:
        """Angle between consecutive beams [rad] (negative when ``clockwise``)."""
        gaps = self.num_beams if self.full_circle or self.num_beams == 1 else self.num_beams - 1
        step = self.fov / gaps
        return -step if self.clockwise else step

    @property
    def angles(self) -> np.ndarray:
        """Beam angles in the robot frame ``(num_beams,)`` [rad]."""
        return self.angle_min + self.angle_increment * np.arange(self.num_beams)


class ScanOutput:
    """Turns raw first-hit distances into a ROS-convention :class:`LaserScan`."""

    def __init__(self, config: LidarConfig, world: World) -> None:
        self.config = config
        self.world = world
        angles = config.angles
        self._cos, self._sin = np.cos(angles), np.sin(angles)
        n = config.num_beams
        self.dir_x, self.dir_y = np.empty(n), np.empty(n)
        self._tmp = np.empty(n)
        self._noise = np.empty(n)
        self._mask = np.empty(n, dtype=bool)
        self.random = (
            config.noise_std > 0.0
            or config.noise_per_metre > 0.0
            or config.dropout_prob > 0.0
            or config.mixed_pixel_prob > 0.0
        )
        """Whether the sensor model draws random numbers (noise, dropouts, mixed pixels)."""
        self._effects = (
            RangeEffects(config, config.backend == "numba")
            if config.mixed_pixel_prob > 0.0 or config.noise_per_metre > 0.0
            else None
        )

    def sensor_pose(self) -> np.ndarray:
        """The laser's world pose now: the robot's true pose with the mount composed."""
        return mounted_pose(self.world.robot_pose, self.config.mount)

    def beam_directions(self, theta: float) -> tuple[np.ndarray, np.ndarray]:
        """World-frame unit beam directions for heading ``theta`` (into reused buffers)."""
        c, s = math.cos(theta), math.sin(theta)
        np.multiply(self._cos, c, out=self.dir_x)
        np.multiply(self._sin, s, out=self._tmp)
        self.dir_x -= self._tmp
        np.multiply(self._cos, s, out=self.dir_y)
        np.multiply(self._sin, c, out=self._tmp)
        self.dir_y += self._tmp
        return self.dir_x, self.dir_y

    def finish(self, ranges: np.ndarray, rng: np.random.Generator | None) -> LaserScan:
        """Apply the range limits, noise and dropout to first-hit distances ``ranges`` [m]
        (in place) and wrap a copy of them in a :class:`LaserScan`."""
        cfg = self.config
        mask = self._mask
        np.copyto(ranges, np.inf, where=np.greater(ranges, cfg.range_max, out=mask))
        np.copyto(ranges, -np.inf, where=np.less(ranges, cfg.range_min, out=mask))
        if self.random:
            if rng is None:
                raise ValueError(
                    "Lidar.scan needs an rng when noise_std, dropout_prob or mixed_pixel_prob > 0"
                )
            self._perturb(ranges, rng)
        return self.wrap(ranges)

    def wrap(self, ranges: np.ndarray) -> LaserScan:
        """A :class:`LaserScan` of (a copy of) ``ranges`` with the config's layout."""
        cfg = self.config
        return LaserScan(
            angle_min=cfg.angle_min,
            angle_increment=cfg.angle_increment,
            range_min=cfg.range_min,
            range_max=cfg.range_max,
            ranges=ranges,
            time_increment=cfg.time_increment,
            scan_time=cfg.scan_time,
        )

    def _perturb(self, ranges: np.ndarray, rng: np.random.Generator) -> None:
        cfg = self.config
        if self._effects is not None:  # mixed pixels, range-dependent noise
            self._effects.apply(ranges, rng)
        elif cfg.noise_std > 0.0:  # the draws and arithmetic of the constant-noise model
            np.isfinite(ranges, out=self._mask)
            rng.standard_normal(out=self._noise)
            self._noise *= cfg.noise_std
            np.add(ranges, self._noise, out=ranges, where=self._mask)
            np.clip(ranges, cfg.range_min, cfg.range_max, out=ranges, where=self._mask)
        if cfg.dropout_prob > 0.0:
            rng.random(out=self._noise)
            np.copyto(ranges, np.nan, where=np.less(self._noise, cfg.dropout_prob, out=self._mask))
