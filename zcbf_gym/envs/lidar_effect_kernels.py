"""The real-sensor range model compiled with numba: mixed pixels, range-dependent noise,
clipping and dropouts in one pass (:mod:`zcbf_gym.envs.lidar_effects` holds the model's
description and the numpy reference, used by ``LidarConfig.backend == "numpy"``).

The random numbers are drawn by the caller from the env's generator, in the reference's
order, so both backends give the same scan for the same seed.
"""

from __future__ import annotations

import math

import numpy as np

from zcbf_gym.common.jit import kernel


@kernel
def mix_pixels_kernel(
    ranges: np.ndarray,
    select: np.ndarray,
    blend: np.ndarray,
    probability: float,
    jump: float,
    full_circle: bool,
    original: np.ndarray,
) -> None:
    """Mixed pixels in place: a finite beam whose range differs by more than ``jump`` [m]
    from a finite neighbour's (the larger difference; the left one on a tie) becomes
    ``r + blend[i] (r_neighbour - r)`` when ``select[i] < probability``. Neighbours are
    read from ``original`` (a scratch copy), so a blend never feeds the next beam's."""
    n = ranges.shape[0]
    original[:] = ranges
    for i in range(n):
        r = original[i]
        if not math.isfinite(r):
            continue
        to_left, to_right = 0.0, 0.0
        if i > 0 or full_circle:
            left = original[i - 1]  # i - 1 = -1 wraps to the last beam
            if math.isfinite(left):
                to_left = left - r
        if i < n - 1 or full_circle:
            right = original[(i + 1) % n]
            if math.isfinite(right):
                to_right = right - r
        step = to_left if abs(to_left) >= abs(to_right) else to_right
        if abs(step) > jump and select[i] < probability:
            ranges[i] = r + blend[i] * step


@kernel
def add_range_noise(
    ranges: np.ndarray,
    normals: np.ndarray,
    noise_std: float,
    noise_per_metre: float,
    range_min: float,
    range_max: float,
) -> None:
    """Gaussian noise of standard deviation ``max(noise_std, noise_per_metre * r)`` [m]
    on every finite beam, clipped to ``[range_min, range_max]``."""
    for i in range(ranges.shape[0]):
        r = ranges[i]
        if math.isfinite(r):
            std = max(noise_per_metre * abs(r), noise_std)
            ranges[i] = min(max(r + normals[i] * std, range_min), range_max)
