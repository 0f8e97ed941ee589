"""The compiled DBSCAN gives the labels of the numpy reference and of scikit-learn."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support.scan_cases import Box, Circle, random_scene, ray_cast

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.perception.clustering import (
    CLUSTERING_BACKENDS,
    cluster_points,
    dbscan_labels_from_pairs,
)
from zcbf_gym.perception.config import BACKENDS
from zcbf_gym.perception.kernels.clustering import all_finite, dbscan_labels

PARAMETERS = [(0.15, 3), (0.2, 3), (0.3, 5), (0.15, 1)]


def all_three(points: np.ndarray, eps: float, min_points: int) -> np.ndarray:
    """The numba labels, after checking them against numpy's and scikit-learn's."""
    numba = cluster_points(points, eps, min_points, backend="numba")
    np.testing.assert_array_equal(numba, cluster_points(points, eps, min_points, backend="numpy"))
    np.testing.assert_array_equal(numba, cluster_points(points, eps, min_points, "sklearn"))
    return numba


def brute_force_labels(points: np.ndarray, eps: float, min_points: int) -> np.ndarray:
    """The numpy reference's label rule fed with pairs from the full distance matrix."""
    d2 = ((points[:, None, :] - points[None, :, :]) ** 2).sum(-1)
    with np.errstate(invalid="ignore"):
        first, second = np.nonzero(np.triu(d2 <= eps * eps, k=1))
    return dbscan_labels_from_pairs(points.shape[0], np.column_stack((first, second)), min_points)


def cluttered_scan(rng: np.random.Generator, n_beams: int) -> tuple[LaserScan, np.ndarray]:
    """Discs and boxes, a wall, range noise, and NaN / +-inf / out-of-range readings."""
    pose = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-np.pi, np.pi)])
    obstacles = random_scene(rng, int(rng.integers(1, 25)), tuple(pose))
    obstacles.append(Box((pose[0] + 2.0, pose[1]), (0.05, 2.5), float(rng.uniform(-1, 1))))
    scan = ray_cast(obstacles, tuple(pose), n_beams=n_beams, noise_std=0.01, rng=rng)
    ranges = scan.ranges.copy()
    bad = rng.random(n_beams)
    ranges[bad < 0.05] = np.nan
    ranges[(bad >= 0.05) & (bad < 0.08)] = -np.inf
    ranges[(bad >= 0.08) & (bad < 0.1)] = 0.01  # below range_min
    spurious = rng.random(n_beams) < 0.03  # isolated returns: noise points
    ranges[spurious] = rng.uniform(0.2, 3.4, int(spurious.sum()))
    scan = LaserScan(scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max, ranges)
    return scan, pose


def test_backends_listed_as_in_the_config() -> None:
    assert CLUSTERING_BACKENDS == BACKENDS


@pytest.mark.parametrize("n_beams", [1, 2, 7, 90, 360, 1440, 4000])
@pytest.mark.parametrize(("eps", "min_points"), PARAMETERS)
def test_equals_numpy_and_sklearn_on_cluttered_scans(n_beams, eps, min_points) -> None:
    rng = np.random.default_rng(n_beams + int(100 * eps) + min_points)
    n_clusters = 0
    for _ in range(4 if n_beams < 4000 else 1):
        scan, pose = cluttered_scan(rng, n_beams)
        labels = all_three(scan.to_points(pose), eps, min_points)
        n_clusters += int(labels.max()) + 1 if labels.size else 0
    if n_beams >= 90:
        assert n_clusters >= 4  # the scans do hold clusters (and the wall)


def test_empty_single_and_all_invalid() -> None:
    assert dbscan_labels(np.empty((0, 2)), 0.15, 3).shape == (0,)
    np.testing.assert_array_equal(dbscan_labels(np.zeros((1, 2)), 0.15, 1), [0])
    np.testing.assert_array_equal(dbscan_labels(np.zeros((1, 2)), 0.15, 2), [-1])
    scan = LaserScan(0.0, 0.1, 0.1, 3.5, np.full(50, np.nan))
    assert cluster_points(scan.to_points(), 0.15, 3).shape == (0,)


def test_duplicates_and_one_dense_clump() -> None:
    points = np.vstack((np.zeros((40, 2)), np.full((3, 2), 5.0), [[5.0, 5.1]]))
    labels = all_three(points, 0.15, 4)
    np.testing.assert_array_equal(labels, [0] * 40 + [1] * 4)


def test_far_from_the_origin_and_widely_spread() -> None:
    rng = np.random.default_rng(3)
    local = np.cumsum(rng.uniform(0.0, 0.12, (300, 2)) * rng.choice([-1, 1], (300, 2)), axis=0)
    for offset in (1e6, -3e8):
        all_three(local + offset, 0.15, 3)
    # Kilometres apart: the cells are wider than eps there (at most 2**20 per axis).
    spread = np.vstack((local, local + 1e9, local - [2e9, 0.0]))
    np.testing.assert_array_equal(
        dbscan_labels(spread, 0.15, 3), brute_force_labels(spread, 0.15, 3)
    )


def test_coordinates_near_the_float_limit_fall_back_to_one_cell() -> None:
    points = np.array([[-1.5e308, 0.0], [1.5e308, 0.0], [1.5e308, 0.1], [1.5e308, 0.2]])
    np.testing.assert_array_equal(dbscan_labels(points, 0.15, 2), [-1, 0, 0, 0])


def test_exactly_eps_apart_is_a_neighbour() -> None:
    # 0.5 and 0.25 are exact in binary: d^2 = eps^2 exactly, inclusive as in scikit-learn.
    points = np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [1.0, 0.25]])
    np.testing.assert_array_equal(all_three(points, 0.5, 3), [0, 0, 0, 0])


def test_shared_border_point_goes_to_the_first_expanded_cluster() -> None:
    cluster_a = np.array([[-1.0, 0.0], [-1.5, 0.0], [-2.0, 0.0], [-1.25, 0.3], [-1.75, 0.3]])
    for parts in ([cluster_a, [[0.0, 0.0]], -cluster_a], [-cluster_a, [[0.0, 0.0]], cluster_a]):
        labels = all_three(np.vstack(parts), 1.05, 4)
        np.testing.assert_array_equal(labels, [0] * 6 + [1] * 5)


def test_rejects_non_finite_points_through_the_compiled_check() -> None:
    assert all_finite(np.zeros((3, 2))) and all_finite(np.empty((0, 2)))
    for bad in (np.nan, np.inf, -np.inf):
        points = np.zeros((3, 2))
        points[2, 1] = bad
        assert not all_finite(points)
        with pytest.raises(ValueError, match="finite"):
            cluster_points(points, 0.15, 3)
    with pytest.raises(ValueError, match="backend"):
        cluster_points(np.zeros((3, 2)), 0.15, 3, backend="cuda")


def test_non_contiguous_and_integer_input() -> None:
    points = np.arange(40, dtype=np.int64).reshape(-1, 4)[:, ::2] // 4
    expected = cluster_points(np.ascontiguousarray(points, dtype=float), 1.5, 2, "sklearn")
    np.testing.assert_array_equal(cluster_points(points, 1.5, 2), expected)


integer_points = st.lists(
    st.tuples(st.integers(-6, 6), st.integers(-6, 6)), min_size=1, max_size=60
).map(lambda xs: np.array(xs, dtype=np.float64))


@settings(max_examples=100, deadline=None)
@given(
    points=integer_points,
    eps=st.sampled_from([1.1, 1.5, 2.3]),
    min_points=st.integers(1, 7),
    seed=st.integers(0, 2**16),
)
def test_equals_the_references_on_random_integer_points(points, eps, min_points, seed) -> None:
    # Duplicates, dense overlaps and shared border points; no pair at exactly eps.
    order = np.random.default_rng(seed).permutation(points.shape[0])
    all_three(points[order], eps, min_points)


@settings(max_examples=100, deadline=None)
@given(
    n=st.integers(1, 120),
    scale=st.sampled_from([0.05, 0.3, 3.0]),
    seed=st.integers(0, 2**16),
)
def test_equals_numpy_on_random_real_points(n, scale, seed) -> None:
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(n, 2)) * scale
    np.testing.assert_array_equal(
        dbscan_labels(points, 0.15, 3), cluster_points(points, 0.15, 3, backend="numpy")
    )


def test_equals_numpy_on_every_recorded_scan_in_the_world_frame(real_scans) -> None:
    pose = np.array([0.4, -1.2, 2.5])  # any pose: the world frame the pipeline clusters in
    n_clusters = 0
    for scan in real_scans:
        points = scan.to_points(pose)
        labels = dbscan_labels(points, 0.15, 3)
        np.testing.assert_array_equal(labels, cluster_points(points, 0.15, 3, backend="numpy"))
        n_clusters += int(labels.max()) + 1
    assert n_clusters > len(real_scans)  # walls, furniture and people: several per scan


@pytest.mark.slow
@pytest.mark.parametrize(("eps", "min_points"), PARAMETERS[1:])
def test_equals_numpy_on_every_recorded_scan_other_parameters(real_scans, eps, min_points):
    for scan in real_scans:
        points = scan.to_points()
        np.testing.assert_array_equal(
            dbscan_labels(points, eps, min_points),
            cluster_points(points, eps, min_points, backend="numpy"),
        )


def test_circle_and_wall_analytic() -> None:
    scan = ray_cast([Circle((1.0, 0.0), 0.2), Box((0.0, 2.0), (1.0, 0.05), 0.0)])
    labels = all_three(scan.to_points(), 0.15, 3)
    assert labels.max() == 1 and np.all(labels >= 0)
