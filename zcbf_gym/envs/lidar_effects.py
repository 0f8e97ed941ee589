"""What a real LiDAR on a moving robot adds to the ideal scan (all off by default).

- **Range-dependent noise**: the standard deviation is ``max(noise_std, noise_per_metre
  * r)`` [m], the form datasheets give ("+-10 mm up to 1 m, 1 % of the range beyond").
- **Mixed pixels**: a beam whose footprint straddles a depth edge returns a blend of the
  foreground and the background. A valid beam whose range differs by more than
  ``mixed_pixel_jump`` [m] from a valid neighbour's is at an edge; with probability
  ``mixed_pixel_prob`` its range becomes ``r + U (r_neighbour - r)``, ``U ~ U(0, 1)``
  (the neighbour across the larger jump). Nothing else is touched.
- **Scan skew** (``time_increment`` > 0): beam ``i`` is taken ``(n - 1 - i) *
  time_increment`` [s] before the last beam, which is taken now (the scan's ROS stamp,
  beam 0's time, is ``now - (n - 1) * time_increment``). :class:`Sweep` keeps the robot's
  poses and inputs of the last control periods, so each beam is cast from the true pose
  at its own instant (exact for the robot: it follows arcs; on a collision step the
  robot stopped early and the arc is extrapolated), against obstacles moved back along
  their velocity over the last substep (exact for straight motions; bounces, orbits and
  random-walk turns within the sweep are extrapolated). With every effect on (and
  ``odometry="wheel"``) an env step took 139 us instead of 52 us with the LDS-01 and
  202 us instead of 56 us with the UTM-30LX (``scripts/benchmark_env.py --effects``).
- **Mount** ``(x [m], y [m], yaw [rad])``: the laser's pose in the robot frame. The scan
  is cast from the mounted pose and given in the sensor frame, so a filter that turns it
  into points must compose the same mount onto the odometry pose.

:func:`check_effect_fields` validates these fields of :class:`~.lidar_model.LidarConfig`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from zcbf_gym.common.validation import (
    NON_NEGATIVE,
    POSITIVE,
    check_fields,
    check_real,
    check_reals,
)
from zcbf_gym.envs.lidar_effect_kernels import add_range_noise, mix_pixels_kernel
from zcbf_gym.envs.lidar_kernels import cast_rays_from, sweep_poses

NO_MOUNT = (0.0, 0.0, 0.0)


EFFECT_BOUNDS: dict[str, Mapping[str, Any]] = {
    "noise_per_metre": NON_NEGATIVE,
    "time_increment": NON_NEGATIVE,
    "scan_time": NON_NEGATIVE,
    "mixed_pixel_prob": {"low": 0.0, "high": 1.0},
    "mixed_pixel_jump": POSITIVE,
}
"""Bounds of the effect fields (:func:`~zcbf_gym.common.validation.check_real`)."""


def check_effect_fields(config: object) -> None:
    """Validate (and normalise to floats) the effect fields of a ``LidarConfig``."""
    check_fields(config, check_real, EFFECT_BOUNDS)
    mount = check_reals("LidarConfig", "mount", config.mount, 3)  # type: ignore[attr-defined]
    object.__setattr__(config, "mount", mount)
    sweep = (config.num_beams - 1) * config.time_increment  # type: ignore[attr-defined]
    if config.scan_time > 0.0 and sweep > config.scan_time * (1.0 + 1e-9):  # type: ignore
        raise ValueError(
            f"LidarConfig: the sweep (num_beams - 1) * time_increment = {sweep} s must fit "
            f"in scan_time = {config.scan_time} s"  # type: ignore[attr-defined]
        )
    if config.backend == "pymunk" and config.time_increment > 0.0:  # type: ignore
        raise ValueError("LidarConfig.time_increment > 0 needs backend 'numba' or 'numpy'")


def mounted_pose(pose: np.ndarray, mount: tuple[float, float, float]) -> np.ndarray:
    """The sensor pose ``pose (+) mount`` (a fresh array; ``pose`` itself without a mount)."""
    if mount == NO_MOUNT:
        return pose
    x, y, theta = pose.tolist()
    mx, my, yaw = mount
    c, s = math.cos(theta), math.sin(theta)
    return np.array((x + c * mx - s * my, y + s * mx + c * my, theta + yaw))


class RangeEffects:
    """Mixed pixels, then range-dependent noise clipped to the range limits, in place.

    Random numbers, from the env's generator in this order: ``2 n`` uniforms for the
    mixed pixels (which beams, where between the ranges), ``n`` normals for the noise.

    Args:
        config: the LiDAR's config.
        compiled: the numba kernels of :mod:`~zcbf_gym.envs.lidar_effect_kernels` (else
            the numpy reference below, the same arithmetic).
    """

    def __init__(self, config: object, compiled: bool) -> None:
        n = config.num_beams  # type: ignore[attr-defined]
        self.config = config
        self.compiled = compiled
        self._draws = np.empty((2, n))
        self._normals = np.empty(n)
        self._scratch = np.empty(n)

    def apply(self, ranges: np.ndarray, rng: np.random.Generator) -> None:
        cfg = self.config
        if cfg.mixed_pixel_prob > 0.0:  # type: ignore[attr-defined]
            rng.random(out=self._draws)
            select, blend = self._draws
            args = (cfg.mixed_pixel_prob, cfg.mixed_pixel_jump, cfg.full_circle)  # type: ignore
            if self.compiled:
                mix_pixels_kernel(ranges, select, blend, *args, self._scratch)
            else:
                mix_pixels_numpy(ranges, select, blend, *args)
        if cfg.noise_std > 0.0 or cfg.noise_per_metre > 0.0:  # type: ignore[attr-defined]
            rng.standard_normal(out=self._normals)
            args = (cfg.noise_std, cfg.noise_per_metre, cfg.range_min, cfg.range_max)  # type: ignore
            if self.compiled:
                add_range_noise(ranges, self._normals, *args)
            else:
                add_range_noise_numpy(ranges, self._normals, *args)


def mix_pixels_numpy(
    ranges: np.ndarray,
    select: np.ndarray,
    blend: np.ndarray,
    probability: float,
    jump: float,
    full_circle: bool,
) -> None:
    """The numpy reference of :func:`~.lidar_effect_kernels.mix_pixels_kernel`."""
    original = np.where(np.isfinite(ranges), ranges, np.nan)
    if full_circle:
        left, right = np.roll(original, 1), np.roll(original, -1)
    else:
        left = np.concatenate(([np.nan], original[:-1]))
        right = np.concatenate((original[1:], [np.nan]))
    with np.errstate(invalid="ignore"):
        to_left = np.nan_to_num(left - original, nan=0.0)
        to_right = np.nan_to_num(right - original, nan=0.0)
    step = np.where(np.abs(to_left) >= np.abs(to_right), to_left, to_right)
    mixed = (np.abs(step) > jump) & (select < probability)
    np.add(ranges, blend * step, out=ranges, where=mixed)


def add_range_noise_numpy(
    ranges: np.ndarray,
    normals: np.ndarray,
    noise_std: float,
    noise_per_metre: float,
    range_min: float,
    range_max: float,
) -> None:
    """The numpy reference of :func:`~.lidar_effect_kernels.add_range_noise`."""
    finite = np.isfinite(ranges)
    std = np.maximum(noise_per_metre * np.abs(np.where(finite, ranges, 0.0)), noise_std)
    noisy = np.clip(ranges + normals * std, range_min, range_max)
    np.copyto(ranges, noisy, where=finite)


class Sweep:
    """The robot's recent motion, to cast each beam of a skewed sweep from its own pose.

    Args:
        config: the LiDAR's config (``time_increment`` > 0, ``angles``, ``mount``).
        control_period: time between two :meth:`record` calls [s].
        start: the robot's start pose (x, y, unwrapped theta); before it the robot stood.
        compiled: use the numba kernels (else the numpy reference of them).
    """

    def __init__(
        self, config: object, control_period: float, start: np.ndarray, compiled: bool
    ) -> None:
        n = config.num_beams  # type: ignore[attr-defined]
        self.config = config
        self.control_period = float(control_period)
        sweep = (n - 1) * config.time_increment  # type: ignore[attr-defined]
        rows = math.ceil(sweep / self.control_period) + 2
        self.history_pose = np.tile(np.asarray(start, dtype=np.float64), (rows, 1))
        self.history_input = np.zeros((rows, 2))
        self.taus = config.time_increment * np.arange(n - 1, -1, -1.0)  # type: ignore
        self.beam_angles = np.asarray(config.angles, dtype=np.float64)  # type: ignore
        self.beam_cos, self.beam_sin = np.cos(self.beam_angles), np.sin(self.beam_angles)
        self.origins = np.empty((n, 5))
        self.compiled = compiled

    def record(self, pose: np.ndarray, u: np.ndarray) -> None:
        """The robot reached ``pose`` (unwrapped heading) holding ``u = (v, w)``."""
        self.history_pose[1:] = self.history_pose[:-1]
        self.history_input[1:] = self.history_input[:-1]
        self.history_pose[0] = pose
        self.history_input[0] = u

    def beam_origins(self) -> np.ndarray:
        """Sensor pose of every beam ``(num_beams, 5)``: x, y, heading, its cosine and
        sine (a reused buffer)."""
        args = (self.taus, self.history_pose, self.history_input, self.control_period)
        mount = self.config.mount  # type: ignore[attr-defined]
        if self.compiled:
            sweep_poses(*args, *mount, self.origins)
        else:
            self.origins[...] = sweep_poses_numpy(*args, mount)
        return self.origins

    def cast(
        self, centres: np.ndarray, velocities: np.ndarray, tables: tuple, ranges: np.ndarray
    ) -> None:
        """First hits of the skewed sweep into ``ranges`` (range limits applied).

        ``tables``: ``(seg_start, seg_end, seg_normal, seg_owner, circle_owner,
        circle_radius)`` of the world's shape tables.
        """
        cfg = self.config
        limits = (float(cfg.range_min), float(cfg.range_max))  # type: ignore[attr-defined]
        origins = self.beam_origins()
        head = (origins, self.beam_angles, self.beam_cos, self.beam_sin, self.taus)
        head = (*head, centres, velocities)
        if self.compiled:
            cast_rays_from(*head, *tables, *limits, ranges)
        else:
            ranges[...] = cast_rays_from_numpy(*head, *tables, *limits)


def sweep_poses_numpy(
    taus: np.ndarray,
    history_pose: np.ndarray,
    history_input: np.ndarray,
    period: float,
    mount: tuple[float, float, float],
) -> np.ndarray:
    """The numpy reference of :func:`~.lidar_kernels.sweep_poses` (plain sines)."""
    k = np.minimum((taus / period).astype(np.intp), len(history_pose) - 1)
    back = taus - k * period
    x, y, theta = history_pose[k].T
    v, w = history_input[k].T
    turn = -w * back
    small = np.abs(turn) < 1e-9
    with np.errstate(divide="ignore", invalid="ignore"):
        forward = np.where(small, -v * back * (1.0 - turn * turn / 6.0), v / w * np.sin(turn))
        lateral = np.where(small, -v * back * (turn / 2.0), v / w * 2.0 * np.sin(0.5 * turn) ** 2)
    c, s = np.cos(theta), np.sin(theta)
    x, y, theta = x + forward * c - lateral * s, y + forward * s + lateral * c, theta + turn
    c, s = np.cos(theta), np.sin(theta)
    mx, my, yaw = mount
    heading = theta + yaw
    return np.column_stack(
        (x + c * mx - s * my, y + s * mx + c * my, heading, np.cos(heading), np.sin(heading))
    )


def cast_rays_from_numpy(
    origins: np.ndarray,
    beam_angles: np.ndarray,
    beam_cos: np.ndarray,
    beam_sin: np.ndarray,
    taus: np.ndarray,
    centres: np.ndarray,
    velocities: np.ndarray,
    seg_start: np.ndarray,
    seg_end: np.ndarray,
    seg_normal: np.ndarray,
    seg_owner: np.ndarray,
    circle_owner: np.ndarray,
    circle_radius: np.ndarray,
    range_min: float,
    range_max: float,
) -> np.ndarray:
    """The numpy reference of :func:`~.lidar_kernels.cast_rays_from`: dense
    ``(beams, edges)`` and ``(beams, circles)`` tables, the same arithmetic."""
    c, s = origins[:, 3], origins[:, 4]
    dx = (c * beam_cos - s * beam_sin)[:, None]
    dy = (s * beam_cos + c * beam_sin)[:, None]
    moved = centres[None, :, :] - taus[:, None, None] * velocities[None, :, :]
    moved -= origins[:, None, :2]
    rel = moved[:, seg_owner]  # (beams, edges, 2)
    ax, ay = rel[..., 0] + seg_start[:, 0], rel[..., 1] + seg_start[:, 1]
    bx, by = rel[..., 0] + seg_end[:, 0], rel[..., 1] + seg_end[:, 1]
    facing = ax * seg_normal[:, 0] + ay * seg_normal[:, 1]
    numer, other = dx * ay - dy * ax, bx * dy - by * dx
    with np.errstate(divide="ignore", invalid="ignore"):
        t = facing / (numer + other)
        hit = (facing >= 0.0) & (numer >= 0.0) & (other >= 0.0) & ~np.isnan(t)
        best = np.min(np.where(hit, t, np.inf), axis=1, initial=np.inf)
        q = moved[:, circle_owner]
        qx, qy = q[..., 0], q[..., 1]
        along, across = dx * qx + dy * qy, dy * qx - dx * qy
        square = (circle_radius - across) * (circle_radius + across)
        t = along - np.sqrt(square)
        hit = (square >= 0.0) & (t >= 0.0)
        best = np.minimum(best, np.min(np.where(hit, t, np.inf), axis=1, initial=np.inf))
    best[best > range_max] = np.inf
    best[best < range_min] = -np.inf
    return best
