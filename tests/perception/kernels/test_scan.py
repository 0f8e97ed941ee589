"""The compiled scan-to-world step gives the numpy points and bearings bit for bit, and the
pipeline's front (points, clusters, chunks) is the same with either backend."""

from __future__ import annotations

import numpy as np
import pytest
from support.scan_cases import random_scene, ray_cast

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.perception import LocalPerception, PerceptionConfig
from zcbf_gym.perception.deskew import deskewed_points, first_beam_offset
from zcbf_gym.perception.kernels.scan import world_points, world_points_deskewed
from zcbf_gym.perception.segmentation import beam_bearings


def compiled(scan: LaserScan, pose: np.ndarray) -> tuple:
    return world_points(
        scan.ranges, scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max, pose
    )


@pytest.mark.parametrize("n_beams", [0, 1, 5, 360, 4000])
@pytest.mark.parametrize("increment_sign", [1.0, -1.0])
def test_points_bearings_and_counts_equal_numpy(n_beams, increment_sign) -> None:
    rng = np.random.default_rng(n_beams)
    for _ in range(5):
        ranges = rng.uniform(-0.5, 5.0, n_beams)
        kind = rng.random(n_beams)
        ranges[kind < 0.1] = np.nan
        ranges[(kind >= 0.1) & (kind < 0.2)] = np.inf
        ranges[(kind >= 0.2) & (kind < 0.25)] = -np.inf
        increment = increment_sign * rng.uniform(1e-3, 0.1)
        scan = LaserScan(rng.uniform(-4, 4), increment, 0.1, 3.5, ranges)
        pose = np.array([rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-10, 10)])
        points, bearings, n_nan, n_inf = compiled(scan, pose)
        np.testing.assert_array_equal(points, scan.to_points(pose))
        np.testing.assert_array_equal(
            bearings, beam_bearings(scan.angles[scan.valid_mask()], pose[2])
        )
        assert n_nan == np.isnan(ranges).sum() and n_inf == np.isinf(ranges).sum()
        assert points.shape == (scan.valid_mask().sum(), 2)


def test_range_limits_are_inclusive() -> None:
    scan = LaserScan(0.0, 0.5, 0.5, 2.0, [0.5, 2.0, 0.4999, 2.0001])
    points, bearings, n_nan, n_inf = compiled(scan, np.zeros(3))
    np.testing.assert_allclose(points, [[0.5, 0.0], [2.0 * np.cos(0.5), 2.0 * np.sin(0.5)]])
    assert bearings.tolist() == [0.0, 0.5] and n_nan == n_inf == 0


def front_of(config: PerceptionConfig, scans: list, poses: list) -> list[tuple]:
    perception = LocalPerception(config)
    out = []
    for k, (scan, pose) in enumerate(zip(scans, poses, strict=True)):
        result = perception.update(scan, pose, 0.1 * k)
        keys = ("n_dropped", "n_nan", "n_inf", "n_points", "n_dbscan_clusters", "n_clusters")
        out.append((result.points, result.labels, [result.diagnostics[key] for key in keys]))
    return out


def test_pipeline_front_is_the_same_with_either_backend() -> None:
    rng = np.random.default_rng(5)
    scans, poses = [], []
    for _ in range(15):
        pose = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-np.pi, np.pi)])
        scan = ray_cast(random_scene(rng, 20, tuple(pose)), tuple(pose), noise_std=0.01, rng=rng)
        ranges = scan.ranges.copy()
        ranges[rng.random(ranges.shape[0]) < 0.05] = np.nan
        scans.append(LaserScan(-np.pi, scan.angle_increment, 0.12, 3.5, ranges))
        poses.append(pose)
    for options in ({}, {"max_segment_length": None}, {"clustering_method": "sklearn"}):
        numba = front_of(PerceptionConfig(**options), scans, poses)
        numpy = front_of(PerceptionConfig(backend="numpy", **options), scans, poses)
        for (p_a, l_a, d_a), (p_b, l_b, d_b) in zip(numba, numpy, strict=True):
            np.testing.assert_array_equal(p_a, p_b)
            np.testing.assert_array_equal(l_a, l_b)
            assert d_a == d_b


@pytest.mark.parametrize("n_beams", [0, 1, 360, 4000])
@pytest.mark.parametrize("pose_beam", ["last", "first"])
def test_deskewed_points_equal_numpy(n_beams, pose_beam) -> None:
    rng = np.random.default_rng(n_beams + 7)
    for _ in range(5):
        ranges = rng.uniform(-0.5, 5.0, n_beams)
        ranges[rng.random(n_beams) < 0.1] = np.nan
        scan = LaserScan(
            rng.uniform(-4, 4), rng.uniform(1e-3, 0.1), 0.1, 3.5, ranges, time_increment=1e-4
        )
        pose = np.array([rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-10, 10)])
        rates = rng.uniform(-2.0, 2.0, 3)
        offset = first_beam_offset(scan, pose_beam)
        points, bearings, n_nan, n_inf = world_points_deskewed(
            scan.ranges,
            scan.angle_min,
            scan.angle_increment,
            scan.range_min,
            scan.range_max,
            pose,
            rates,
            offset,
            scan.time_increment,
        )
        expected_points, expected_bearings = deskewed_points(scan, pose, rates, offset)
        np.testing.assert_array_equal(points, expected_points)
        np.testing.assert_array_equal(bearings, expected_bearings)
        assert n_nan == np.isnan(ranges).sum() and n_inf == np.isinf(ranges).sum()


def test_the_deskewed_front_is_the_same_with_either_backend() -> None:
    # A sensor driving and turning while it sweeps: every scan after the first deskewed.
    rng = np.random.default_rng(5)
    scans, poses = [], []
    for k in range(8):
        pose = np.array([0.1 * k, 0.05 * k, 0.2 * k])
        scan = ray_cast(random_scene(rng, 20, tuple(pose)), tuple(pose), noise_std=0.01, rng=rng)
        ranges = scan.ranges.copy()
        scans.append(LaserScan(-np.pi, scan.angle_increment, 0.12, 3.5, ranges, 2e-4, 0.1))
        poses.append(pose)
    for pose_beam in ("last", "first"):
        numba = front_of(PerceptionConfig(pose_beam=pose_beam), scans, poses)
        numpy = front_of(PerceptionConfig(backend="numpy", pose_beam=pose_beam), scans, poses)
        for (p_a, l_a, d_a), (p_b, l_b, d_b) in zip(numba, numpy, strict=True):
            np.testing.assert_array_equal(p_a, p_b)
            np.testing.assert_array_equal(l_a, l_b)
            assert d_a == d_b
    # Deskewing moved the points: the first scan (no motion known yet) is as before.
    plain = front_of(PerceptionConfig(deskew=False), scans, poses)
    np.testing.assert_array_equal(plain[0][0], numba[0][0])
    assert not np.array_equal(plain[1][0], numba[1][0])
