"""DBSCAN clustering: the fast method (both backends) must give scikit-learn's labels exactly."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from zcbf_gym.perception.clustering import (
    CLUSTERING_METHODS,
    _core_components,
    cluster_points,
)

# The pipeline's defaults (zcbf_gym/perception/config.py) and two coarser settings.
PARAMETERS = [(0.15, 3), (0.2, 3), (0.3, 5)]


def both(points: np.ndarray, eps: float, min_points: int) -> tuple[np.ndarray, np.ndarray]:
    """The "fast" labels (both backends, checked equal) and scikit-learn's."""
    fast = cluster_points(points, eps, min_points, method="fast")
    numpy = cluster_points(points, eps, min_points, method="fast", backend="numpy")
    np.testing.assert_array_equal(fast, numpy)
    return fast, cluster_points(points, eps, min_points, method="sklearn")


def test_methods_listed() -> None:
    assert CLUSTERING_METHODS == ("fast", "sklearn")


def test_two_groups_and_noise_analytic() -> None:
    group_a = np.column_stack((np.arange(5) * 0.1, np.zeros(5)))
    group_b = group_a + np.array([3.0, 0.0])
    noise = np.array([[10.0, 10.0], [-5.0, 2.0]])
    points = np.vstack((group_b[:2], noise[:1], group_a, group_b[2:], noise[1:]))
    labels = cluster_points(points, 0.15, 3)
    assert labels.dtype == np.int64
    # group_b's first point comes first, so it is cluster 0, as scikit-learn numbers it.
    np.testing.assert_array_equal(labels, [0, 0, -1, 1, 1, 1, 1, 1, 0, 0, 0, -1])
    np.testing.assert_array_equal(labels, cluster_points(points, 0.15, 3, method="sklearn"))


@pytest.mark.parametrize("core_b_first", [False, True])
def test_shared_border_point_goes_to_the_first_expanded_cluster(core_b_first: bool) -> None:
    # Border point at x=0 reaches one core point of each cluster and is not core itself
    # (3 neighbours counting itself, min_points 4).
    cluster_a = np.array([[-1.0, 0.0], [-1.5, 0.0], [-2.0, 0.0], [-1.25, 0.3], [-1.75, 0.3]])
    cluster_b = -cluster_a
    border = np.array([[0.0, 0.0]])
    parts = [cluster_b, border, cluster_a] if core_b_first else [cluster_a, border, cluster_b]
    points = np.vstack(parts)
    fast, reference = both(points, 1.05, 4)
    np.testing.assert_array_equal(fast, reference)
    assert fast[5] == 0  # the cluster listed first is expanded first and claims it
    np.testing.assert_array_equal(fast, [0] * 6 + [1] * 5)


def test_min_points_one_makes_every_point_a_cluster_member() -> None:
    points = np.array([[0.0, 0.0], [5.0, 0.0], [5.1, 0.0]])
    np.testing.assert_array_equal(cluster_points(points, 0.2, 1), [0, 1, 1])


def test_empty_and_single_point() -> None:
    assert cluster_points(np.empty((0, 2)), 0.2, 3).shape == (0,)
    np.testing.assert_array_equal(cluster_points(np.zeros((1, 2)), 0.2, 3), [-1])
    np.testing.assert_array_equal(cluster_points(np.zeros((1, 2)), 0.2, 1), [0])


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"points": np.zeros((3, 3))}, ValueError, "points must have shape"),
        ({"points": np.array([[0.0, np.nan]])}, ValueError, "finite"),
        ({"neighbour_distance": 0.0}, ValueError, "neighbour_distance"),
        ({"neighbour_distance": float("inf")}, ValueError, "neighbour_distance"),
        ({"neighbour_distance": "0.2"}, TypeError, "neighbour_distance"),
        ({"min_points": 0}, ValueError, "min_points"),
        ({"min_points": 2.5}, TypeError, "min_points"),
        ({"method": "kmeans"}, ValueError, "method"),
    ],
)
def test_bad_arguments(kwargs: dict, error: type[Exception], match: str) -> None:
    arguments = {"points": np.zeros((4, 2)), "neighbour_distance": 0.2, "min_points": 3}
    arguments.update(kwargs)
    with pytest.raises(error, match=match):
        cluster_points(**arguments)


@pytest.mark.parametrize("n_obstacles", [1, 5, 10, 20, 50])
@pytest.mark.parametrize(("eps", "min_points"), PARAMETERS)
def test_equals_sklearn_on_synthetic_scans(scan_of, scene_of, n_obstacles, eps, min_points) -> None:
    rng = np.random.default_rng(1000 * n_obstacles + int(100 * eps))
    n_clusters_seen = 0
    for _ in range(10):
        pose = (rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-np.pi, np.pi))
        scan = scan_of(scene_of(rng, n_obstacles, pose), pose, noise_std=0.01, rng=rng)
        points = scan.to_points(pose)
        fast, reference = both(points, eps, min_points)
        np.testing.assert_array_equal(fast, reference)
        n_clusters_seen += int(fast.max()) + 1 if fast.size else 0
    assert n_clusters_seen >= 5  # the scenes are not empty


def test_equals_sklearn_on_every_recorded_scan_with_pipeline_defaults(real_scans) -> None:
    n_clusters = 0
    for scan in real_scans:
        fast, reference = both(scan.to_points(), 0.15, 3)
        np.testing.assert_array_equal(fast, reference)
        n_clusters += int(fast.max()) + 1 if fast.size else 0
    assert n_clusters > len(real_scans)  # walls, furniture and people: several per scan


@pytest.mark.parametrize(("eps", "min_points"), PARAMETERS[1:])
def test_equals_sklearn_on_recorded_scans_other_parameters(real_scans, eps, min_points) -> None:
    for scan in real_scans[::7]:
        fast, reference = both(scan.to_points(), eps, min_points)
        np.testing.assert_array_equal(fast, reference)


# Integer coordinates with a non-integer-squared eps: many duplicates, dense overlaps and
# shared border points, but no pair at exactly eps (the documented rounding exception).
integer_points = st.lists(
    st.tuples(st.integers(-6, 6), st.integers(-6, 6)), min_size=1, max_size=60
).map(lambda xs: np.array(xs, dtype=np.float64))


@settings(max_examples=300, deadline=None)
@given(
    points=integer_points,
    eps=st.sampled_from([1.1, 1.5, 2.3]),
    min_points=st.integers(1, 7),
    seed=st.integers(0, 2**16),
)
def test_equals_sklearn_on_random_integer_points(points, eps, min_points, seed) -> None:
    order = np.random.default_rng(seed).permutation(points.shape[0])
    fast, reference = both(points[order], eps, min_points)
    np.testing.assert_array_equal(fast, reference)


@settings(max_examples=200, deadline=None)
@given(
    n=st.integers(1, 80),
    edges=st.lists(st.tuples(st.integers(0, 79), st.integers(0, 79)), max_size=150),
    chain=st.integers(0, 79),
)
def test_core_components_match_scipy(n, edges, chain) -> None:
    pairs = np.array([(min(a, b), max(a, b)) for a, b in edges if a != b and max(a, b) < n])
    chain_pairs = np.array([(i, i + 1) for i in range(min(chain, n - 1))])
    pairs = np.vstack([p.reshape(-1, 2) for p in (pairs, chain_pairs)]).astype(np.int64)
    component = _core_components(n, pairs[:, 0], pairs[:, 1])
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, reference = connected_components(graph, directed=False)
    # Same partition, and each component named by its lowest index.
    for label in np.unique(reference):
        members = np.flatnonzero(reference == label)
        np.testing.assert_array_equal(component[members], members.min())
