"""DBSCAN clustering of LiDAR points (step 1 of the paper's Algorithm 1).

Two methods with identical labels:

- ``"fast"`` (default), in two implementations chosen by ``backend``:

  - ``"numba"`` (default): one compiled call,
    :func:`zcbf_gym.perception.kernels.clustering.dbscan_labels` (grid neighbour search and
    scikit-learn's own expansion loop; no KD tree, no per-call array operations). 18 us
    against the numpy reference's 153 us per 360-beam scan with 20 obstacles in view, on a
    loaded machine (``np.add`` on 8 floats: 0.55 us), with
    ``python scripts/benchmark_perception_front.py``.
  - ``"numpy"``, the reference: neighbour pairs from :class:`scipy.spatial.cKDTree`, core
    points from the pair counts, connected components of the core graph, border points
    attached the way scikit-learn does. About 15x faster than scikit-learn on a 360-beam
    scan (``scripts/benchmark_clustering_ellipse.py``), mostly because it skips
    scikit-learn's per-call validation and its per-point neighbourhood object arrays.
- ``"sklearn"``: :class:`sklearn.cluster.DBSCAN` itself (KD-tree backend, one thread), the
  reference the tests compare ``"fast"`` against on synthetic and recorded scans.

Semantics follow scikit-learn exactly: a point's neighbourhood is every point within
``neighbour_distance`` (inclusive, the point itself counted), a core point has at least
``min_points`` neighbours, clusters are the connected components of core points plus the
non-core points within reach of a core point. Clusters are numbered in order of their
lowest-index core point, and a border point within reach of several clusters gets the
lowest-numbered one -- scikit-learn expands clusters one after another in that order, so
the first expansion that reaches a border point claims it. The only possible difference is
a pair at a distance equal to ``neighbour_distance`` to within rounding, where the two KD
trees may decide differently (scikit-learn accepts whole tree nodes from a bound): a
measure-zero event for real-valued scans.
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.spatial import cKDTree
from threadpoolctl import ThreadpoolController

from zcbf_gym.common.validation import check_choice, check_int, check_real
from zcbf_gym.perception.kernels.clustering import all_finite, dbscan_labels

CLUSTERING_METHODS = ("fast", "sklearn")
DEFAULT_CLUSTERING_METHOD = "fast"
CLUSTERING_BACKENDS = ("numba", "numpy")
"""Implementations of the ``"fast"`` method: compiled kernel or the numpy reference."""


def cluster_points(
    points: np.ndarray,
    neighbour_distance: float,
    min_points: int,
    method: str = DEFAULT_CLUSTERING_METHOD,
    backend: str = "numba",
) -> np.ndarray:
    """DBSCAN labels of 2-D points.

    Args:
        points: ``(m, 2)`` points [m], in scan (beam) order. The order only decides the
            cluster numbering and which cluster claims a shared border point, exactly as in
            scikit-learn.
        neighbour_distance: DBSCAN ``eps`` (the paper's d_p) [m], > 0.
        min_points: DBSCAN ``min_samples`` (the paper's N_min), >= 1; a point counts itself.
        method: one of :data:`CLUSTERING_METHODS`.
        backend: one of :data:`CLUSTERING_BACKENDS`, the implementation of ``"fast"``
            (``"sklearn"`` ignores it).

    Returns:
        ``(m,)`` int64 labels: ``-1`` for noise, clusters numbered ``0 .. k-1``.
    """
    points = _validated_points(points)
    check_real("", "neighbour_distance", neighbour_distance, low=0.0, low_inclusive=False)
    check_int("", "min_points", min_points, low=1)
    check_choice("", "method", method, CLUSTERING_METHODS)
    check_choice("", "backend", backend, CLUSTERING_BACKENDS)
    if points.shape[0] == 0:
        return np.empty(0, dtype=np.int64)
    if method == "sklearn":
        return _cluster_sklearn(points, float(neighbour_distance), int(min_points))
    if backend == "numba":
        return dbscan_labels(points, float(neighbour_distance), int(min_points))
    pairs = cKDTree(points).query_pairs(float(neighbour_distance), output_type="ndarray")
    return dbscan_labels_from_pairs(points.shape[0], pairs, int(min_points))


def dbscan_labels_from_pairs(n_points: int, pairs: np.ndarray, min_points: int) -> np.ndarray:
    """DBSCAN labels, numbered as scikit-learn numbers them, from the neighbour pairs.

    Args:
        n_points: number of points ``m``.
        pairs: ``(n_pairs, 2)`` int array, each unordered pair of distinct points within
            the neighbour distance listed once.
        min_points: DBSCAN ``min_samples``; a point counts itself.

    Returns:
        ``(m,)`` int64 labels, ``-1`` for noise.
    """
    first = pairs[:, 0].astype(np.int64, copy=False)
    second = pairs[:, 1].astype(np.int64, copy=False)
    n_neighbours = (
        1 + np.bincount(first, minlength=n_points) + np.bincount(second, minlength=n_points)
    )
    is_core = n_neighbours >= min_points
    core_first = is_core[first]
    core_second = is_core[second]

    both_core = core_first & core_second
    component = _core_components(n_points, first[both_core], second[both_core])
    # Components named by their lowest core index, renumbered in that order: the order in
    # which scikit-learn's expansion loop meets them.
    roots = component[is_core]
    unique_roots, core_labels = np.unique(roots, return_inverse=True)
    labels = np.full(n_points, -1, dtype=np.int64)
    labels[is_core] = core_labels
    if unique_roots.shape[0] == 0:
        return labels

    # A border point takes the lowest cluster number among the core points that reach it.
    border_of_first = core_second & ~core_first
    border_of_second = core_first & ~core_second
    border = np.concatenate((first[border_of_first], second[border_of_second]))
    reaching = np.concatenate((second[border_of_first], first[border_of_second]))
    if border.shape[0]:
        claim = np.full(n_points, np.iinfo(np.int64).max, dtype=np.int64)
        np.minimum.at(claim, border, labels[reaching])
        claimed = claim != np.iinfo(np.int64).max
        labels[claimed] = claim[claimed]
    return labels


def _core_components(n_points: int, first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """Lowest point index of each point's connected component in the core graph.

    scipy.sparse.csgraph.connected_components gives the same partition but costs ~90 us
    per call on a 360-point scan in input validation alone; this is ~15-30 us. Scan points
    arrive in beam order, so most core edges join consecutive indices: those are merged by
    a cumulative sum into runs first, and only the few remaining edges between runs go
    through min-label propagation with pointer jumping (terminates at the fixed point,
    where every edge joins equal labels, i.e. one label per component).
    """
    consecutive = second == first + 1
    joins_previous = np.zeros(n_points, dtype=bool)
    joins_previous[second[consecutive]] = True
    run_of = np.cumsum(~joins_previous) - 1
    run_start = np.flatnonzero(~joins_previous)

    other = ~consecutive
    run_a = run_of[first[other]]
    run_b = run_of[second[other]]
    between = run_a != run_b
    run_a = run_a[between]
    run_b = run_b[between]
    run_label = np.arange(run_start.shape[0])
    while run_a.shape[0]:
        smaller = np.minimum(run_label[run_a], run_label[run_b])
        updated = run_label.copy()
        np.minimum.at(updated, run_a, smaller)
        np.minimum.at(updated, run_b, smaller)
        updated = updated[updated]
        if np.array_equal(updated, run_label):
            break
        run_label = updated
    # Runs are contiguous index ranges in index order, so the lowest run of a component
    # starts at the component's lowest index.
    return run_start[run_label[run_of]]


def _cluster_sklearn(points: np.ndarray, neighbour_distance: float, min_points: int) -> np.ndarray:
    from sklearn.cluster import DBSCAN

    # One thread: with 2 OpenMP threads on a shared CPU scikit-learn's brute backend took
    # 56 ms per scan; the KD-tree backend is explicit so "auto" cannot pick brute.
    with _thread_controller().limit(limits=1):
        model = DBSCAN(
            eps=neighbour_distance, min_samples=min_points, algorithm="kd_tree", n_jobs=1
        ).fit(points)
    return model.labels_.astype(np.int64, copy=False)


@functools.cache
def _thread_controller() -> ThreadpoolController:
    """One controller for the process: ``threadpool_limits()`` rescans the loaded libraries
    on every call (~7 ms, five times the clustering itself). Built after scikit-learn is
    imported (lazily: it costs ~1 s and only the reference path needs it) so that its
    OpenMP runtime is among the libraries it limits."""
    import sklearn.cluster  # noqa: F401

    return ThreadpoolController()


def _validated_points(points: np.ndarray) -> np.ndarray:
    # Contiguous, so that the kernel compiles one signature for every caller.
    points = np.ascontiguousarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"points must have shape (m, 2), got {points.shape}")
    # Compiled: numpy's isfinite mask and its all() cost ~3 us, a sixth of the clustering.
    if not all_finite(points):
        raise ValueError("points must be finite (drop invalid beams with LaserScan.valid_mask)")
    return points
