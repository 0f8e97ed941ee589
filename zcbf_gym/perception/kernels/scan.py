"""Scan to world points in one compiled call (the start of
:meth:`~zcbf_gym.perception.pipeline.LocalPerception.update`).

The numpy path builds the valid mask twice, the beam angles twice and the points from a
dozen array operations (:meth:`~zcbf_gym.common.laser_scan.LaserScan.to_points`,
:func:`~zcbf_gym.perception.segmentation.beam_bearings`, and the NaN/inf counts of the
diagnostics). This kernel makes one pass over the beams with the same floating-point
operations in the same order, so the points and bearings are the reference's bit for bit.
"""

from __future__ import annotations

import numpy as np

from zcbf_gym.common.jit import kernel

TWO_PI = 2.0 * np.pi


@kernel
def count_readings(ranges: np.ndarray, range_min: float, range_max: float) -> tuple[int, int, int]:
    """``(valid, NaN, +-inf)`` counts of ``ranges`` (valid: within ``[range_min, range_max]``,
    as ROS specifies); the point kernels size their outputs with it."""
    n_valid = 0
    n_nan = 0
    n_inf = 0
    for i in range(ranges.shape[0]):
        r = ranges[i]
        if r >= range_min and r <= range_max:
            n_valid += 1
        elif np.isnan(r):
            n_nan += 1
        elif np.isinf(r):
            n_inf += 1
    return n_valid, n_nan, n_inf


@kernel
def world_points(
    ranges: np.ndarray,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
    pose: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, int, int]:
    """World-frame end points of the valid readings of one scan, and their bearings.

    Args:
        ranges: ``(n,)`` float64 ranges [m] (NaN and +-inf allowed).
        angle_min, angle_increment: angle of beam 0 and between beams [rad].
        range_min, range_max: valid range limits [m] (inclusive, as ROS specifies).
        pose: ``(3,)`` sensor pose ``(x [m], y [m], theta [rad])``, finite.

    Returns:
        ``(points (n_valid, 2) [m], bearings (n_valid,) [rad] in [0, 2 pi), n_nan,
        n_inf)``: valid readings in beam order, world bearings of their beams, and the
        counts of NaN and +-inf readings among all ``n``.
    """
    n = ranges.shape[0]
    n_valid, n_nan, n_inf = count_readings(ranges, range_min, range_max)
    x, y, theta = pose[0], pose[1], pose[2]
    points = np.empty((n_valid, 2))
    bearings = np.empty(n_valid)
    k = 0
    for i in range(n):
        r = ranges[i]
        if r >= range_min and r <= range_max:
            phi = (angle_min + angle_increment * i) + theta
            points[k, 0] = x + r * np.cos(phi)
            points[k, 1] = y + r * np.sin(phi)
            bearings[k] = np.mod(phi, TWO_PI)
            k += 1
    return points, bearings, n_nan, n_inf


@kernel
def world_points_deskewed(
    ranges: np.ndarray,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
    pose: np.ndarray,
    rates: np.ndarray,
    first_offset: float,
    time_increment: float,
) -> tuple[np.ndarray, np.ndarray, int, int]:
    """:func:`world_points` with beam ``i`` taken from the pose ``pose + rates * tau_i``,
    ``tau_i = first_offset + i * time_increment`` [s] (``rates (3,)``: world-frame
    ``(vx [m/s], vy [m/s], w [rad/s])``); the numpy reference is
    :func:`zcbf_gym.perception.deskew.deskewed_points`, the same operations in order."""
    n = ranges.shape[0]
    n_valid, n_nan, n_inf = count_readings(ranges, range_min, range_max)
    points = np.empty((n_valid, 2))
    bearings = np.empty(n_valid)
    k = 0
    for i in range(n):
        r = ranges[i]
        if r >= range_min and r <= range_max:
            tau = first_offset + time_increment * i
            x = pose[0] + rates[0] * tau
            y = pose[1] + rates[1] * tau
            theta = pose[2] + rates[2] * tau
            phi = (angle_min + angle_increment * i) + theta
            points[k, 0] = x + r * np.cos(phi)
            points[k, 1] = y + r * np.sin(phi)
            bearings[k] = np.mod(phi, TWO_PI)
            k += 1
    return points, bearings, n_nan, n_inf
