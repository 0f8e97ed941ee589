"""Tests for zcbf_gym.envs.lidar_effect_kernels against their numpy references."""

from __future__ import annotations

import numpy as np
import pytest

from zcbf_gym.envs.lidar_effect_kernels import add_range_noise, mix_pixels_kernel
from zcbf_gym.envs.lidar_effects import add_range_noise_numpy, mix_pixels_numpy


def scan_with_edges(seed: int, n: int = 400) -> np.ndarray:
    """Piecewise-smooth ranges with steps, gaps (+-inf) and a NaN."""
    rng = np.random.default_rng(seed)
    ranges = np.repeat(rng.uniform(0.3, 5.0, n // 20), 20) + 0.01 * rng.standard_normal(n)
    ranges[rng.choice(n, 30, replace=False)] = np.inf
    ranges[rng.choice(n, 5, replace=False)] = -np.inf
    ranges[7] = np.nan
    return ranges


@pytest.mark.parametrize("full_circle", [True, False])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_mixed_pixels_match_numpy(seed: int, full_circle: bool) -> None:
    ranges = scan_with_edges(seed)
    draws = np.random.default_rng(seed + 10).random((2, len(ranges)))
    ours, reference = ranges.copy(), ranges.copy()
    mix_pixels_kernel(ours, draws[0], draws[1], 0.6, 0.2, full_circle, np.empty(len(ranges)))
    mix_pixels_numpy(reference, draws[0], draws[1], 0.6, 0.2, full_circle)
    np.testing.assert_array_equal(np.isnan(ours), np.isnan(reference))
    finite = np.isfinite(reference)
    np.testing.assert_array_equal(np.isfinite(ours), finite)
    np.testing.assert_allclose(ours[finite], reference[finite], rtol=0, atol=1e-12)
    assert 5 < np.count_nonzero(ours[finite] != ranges[finite]) < 60  # some edges blended


@pytest.mark.parametrize("seed", [0, 1])
def test_range_noise_matches_numpy(seed: int) -> None:
    ranges = scan_with_edges(seed)
    normals = np.random.default_rng(seed).standard_normal(len(ranges))
    ours, reference = ranges.copy(), ranges.copy()
    add_range_noise(ours, normals, 0.01, 0.03, 0.12, 4.0)
    add_range_noise_numpy(reference, normals, 0.01, 0.03, 0.12, 4.0)
    np.testing.assert_array_equal(np.isfinite(ours), np.isfinite(ranges))
    finite = np.isfinite(ranges)
    np.testing.assert_allclose(ours[finite], reference[finite], rtol=0, atol=1e-12)
    assert ours[finite].max() <= 4.0 and ours[finite].min() >= 0.12
    np.testing.assert_array_equal(ours[np.isposinf(ranges)], np.inf)
