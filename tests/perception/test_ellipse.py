"""Minimum bounding ellipses: enclosure always, minimality against an independent solver."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import NonlinearConstraint, minimize

from zcbf_gym.perception.clustering import cluster_points
from zcbf_gym.perception.ellipse import (
    DEFAULT_TOLERANCE,
    ELLIPSE_METHODS,
    ellipse_shape_matrices,
    ellipse_values,
    minimum_bounding_ellipse,
    minimum_bounding_ellipses,
)
from zcbf_gym.perception.ellipse_solvers import COLLINEAR_THICKNESS

MIN_AXIS = 0.02


def reference_area(points: np.ndarray) -> float:
    """Minimum enclosing-ellipse area by SLSQP on the primal log-det problem.

    Ellipse ``{x : ||B x + e|| <= 1}`` with ``B`` upper triangular; area ``pi / det B``.
    Independent of the package: primal instead of dual, a generic NLP solver instead of
    Khachiyan's iteration, started from the scatter ellipse scaled to enclose.
    """
    centre = points.mean(axis=0)
    scale = np.abs(points - centre).max()
    x = (points - centre) / scale
    shape = np.linalg.inv(np.cov(x.T) + 1e-12 * np.eye(2))
    shape /= 1.05 * np.einsum("pi,ij,pj->p", x, shape, x).max()
    upper = np.linalg.cholesky(shape).T
    start = np.array([upper[0, 0], upper[0, 1], upper[1, 1], 0.0, 0.0])

    def residual(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return v[0] * x[:, 0] + v[1] * x[:, 1] + v[3], v[2] * x[:, 1] + v[4]

    def constraint(v: np.ndarray) -> np.ndarray:
        r0, r1 = residual(v)
        return 1.0 - r0**2 - r1**2

    def constraint_jacobian(v: np.ndarray) -> np.ndarray:
        r0, r1 = residual(v)
        return -2.0 * np.column_stack((r0 * x[:, 0], r0 * x[:, 1], r1 * x[:, 1], r0, r1))

    for _ in range(5):  # SLSQP sometimes stops early ("positive directional derivative")
        result = minimize(
            lambda v: -np.log(v[0]) - np.log(v[2]),
            start,
            jac=lambda v: np.array([-1.0 / v[0], 0.0, -1.0 / v[2], 0.0, 0.0]),
            constraints=[{"type": "ineq", "fun": constraint, "jac": constraint_jacobian}],
            bounds=[(1e-6, None), (None, None), (1e-6, None), (None, None), (None, None)],
            method="SLSQP",
            options={"ftol": 1e-14, "maxiter": 1000},
        )
        if result.success:
            break
        start = result.x * [0.999, 1.0, 0.999, 0.999, 0.999]
    else:  # rare: fall back to an interior-point solver from the same start
        result = minimize(
            lambda v: -np.log(v[0]) - np.log(v[2]),
            start,
            jac=lambda v: np.array([-1.0 / v[0], 0.0, -1.0 / v[2], 0.0, 0.0]),
            hess=lambda v: np.diag([v[0] ** -2, 0.0, v[2] ** -2, 0.0, 0.0]),
            constraints=[NonlinearConstraint(constraint, 0.0, np.inf, jac=constraint_jacobian)],
            method="trust-constr",
            options={"gtol": 1e-12, "xtol": 1e-14, "maxiter": 5000},
        )
    assert result.success, result.message
    assert constraint(result.x).min() > -1e-8
    return float(np.pi / (result.x[0] * result.x[2]) * scale**2)


def area(rows: np.ndarray) -> np.ndarray:
    return np.pi * rows[..., 2] * rows[..., 3]


def assert_valid(rows: np.ndarray, clusters: list[np.ndarray], min_axis: float) -> None:
    assert np.all(np.isfinite(rows))
    assert np.all(rows[:, 2] >= rows[:, 3]) and np.all(rows[:, 3] >= min_axis)
    assert np.all(rows[:, 4] > -np.pi / 2) and np.all(rows[:, 4] <= np.pi / 2)
    matrices = ellipse_shape_matrices(rows)
    for row, matrix, cluster in zip(rows, matrices, clusters, strict=True):
        offset = cluster - row[:2]
        assert np.einsum("pi,ij,pj->p", offset, matrix, offset).max() <= 1.0
        assert ellipse_values(row[None], cluster[None]).max() <= 1.0


def stacked(clusters: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    labels = np.repeat(np.arange(len(clusters)), [len(c) for c in clusters])
    return np.vstack(clusters), labels


def scan_clusters(scan_of, scene_of, seed: int, n_obstacles: int = 20) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    pose = (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-np.pi, np.pi))
    points = scan_of(scene_of(rng, n_obstacles, pose), pose, noise_std=0.01, rng=rng).to_points(
        pose
    )
    labels = cluster_points(points, 0.15, 3)
    return [points[labels == i] for i in range(int(labels.max()) + 1)]


def test_methods_listed() -> None:
    assert ELLIPSE_METHODS == ("fast", "todd-yildirim", "khachiyan")


@pytest.mark.parametrize("method", ELLIPSE_METHODS)
@pytest.mark.parametrize("angle", [0.0, 0.4, -1.2, np.pi / 2])
def test_rectangle_corners_analytic(method: str, angle: float) -> None:
    # The minimum ellipse through a rectangle's corners has semi-axes sqrt(2) * half-sides.
    half = np.array([0.5, 0.2])
    corners = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * half
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    points = corners @ rotation.T + [3.0, -7.0]
    row = minimum_bounding_ellipse(points, tolerance=1e-6, method=method)
    np.testing.assert_allclose(row[:2], [3.0, -7.0], atol=1e-4)
    np.testing.assert_allclose(row[2:4], np.sqrt(2) * half, rtol=1e-4)
    expected_angle = angle if angle <= np.pi / 2 else angle - np.pi
    assert abs(np.sin(row[4] - expected_angle)) < 1e-3


def test_triangle_gives_steiner_circumellipse() -> None:
    triangle = np.array([[0.0, 0.0], [1.0, 0.1], [0.3, 0.8]])
    row = minimum_bounding_ellipse(triangle, tolerance=1e-9)
    (ux, uy), (vx, vy) = triangle[1] - triangle[0], triangle[2] - triangle[0]
    triangle_area = 0.5 * abs(ux * vy - uy * vx)
    np.testing.assert_allclose(area(row), 4 * np.pi / (3 * np.sqrt(3)) * triangle_area, rtol=1e-8)
    np.testing.assert_allclose(row[:2], triangle.mean(axis=0), atol=1e-8)


def test_polygon_on_a_circle_gives_the_circle() -> None:
    phi = np.linspace(0, 2 * np.pi, 17, endpoint=False)
    points = 0.3 * np.column_stack((np.cos(phi), np.sin(phi))) + [1.0, 2.0]
    row = minimum_bounding_ellipse(points, tolerance=1e-8)
    np.testing.assert_allclose(row[:4], [1.0, 2.0, 0.3, 0.3], atol=1e-6)


def test_single_point_and_identical_points() -> None:
    for points in (np.array([[4.0, -2.0]]), np.tile([[4.0, -2.0]], (6, 1))):
        row = minimum_bounding_ellipse(points, min_semi_axis=0.05)
        np.testing.assert_allclose(row, [4.0, -2.0, 0.05, 0.05, 0.0])


def test_two_points_and_collinear_points() -> None:
    two = np.array([[0.0, 0.0], [0.6, 0.8]])
    row = minimum_bounding_ellipse(two, min_semi_axis=0.03)
    np.testing.assert_allclose(row[:2], [0.3, 0.4], atol=1e-9)
    np.testing.assert_allclose(row[2], 0.5, rtol=1e-2)  # half the length (+ a hair)
    assert row[3] == 0.03
    np.testing.assert_allclose(row[4], np.arctan2(0.8, 0.6), atol=1e-9)
    line = np.column_stack((np.linspace(-1, 2, 30), np.linspace(-1, 2, 30) * -0.5 + 1))
    row = minimum_bounding_ellipse(line, min_semi_axis=0.03)
    assert_valid(row[None], [line], 0.03)
    np.testing.assert_allclose(row[2], 0.5 * np.hypot(3.0, 1.5), rtol=1e-2)


@pytest.mark.parametrize("seed", range(6))
def test_area_within_tolerance_of_reference_on_scan_clusters(scan_of, scene_of, seed) -> None:
    clusters = [c for c in scan_clusters(scan_of, scene_of, seed) if len(c) >= 3]
    points, labels = stacked(clusters)
    rows = minimum_bounding_ellipses(points, labels, len(clusters), min_semi_axis=1e-6)
    assert_valid(rows, clusters, 1e-6)
    for row, cluster in zip(rows, clusters, strict=True):
        reference = reference_area(cluster)
        ratio = area(row) / reference
        assert 1.0 - 1e-6 <= ratio <= 1.0 + DEFAULT_TOLERANCE + 1e-8, (len(cluster), ratio)


@given(
    n=st.integers(3, 40),
    stretch=st.floats(0.05, 1.0),
    seed=st.integers(0, 2**20),
)
@settings(max_examples=60, deadline=None)
def test_area_within_tolerance_of_reference_on_random_blobs(n, stretch, seed) -> None:
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(n, 2)) * [1.0, stretch] @ np.array([[0.8, 0.6], [-0.6, 0.8]])
    # Clusters thinner than COLLINEAR_THICKNESS are treated as collinear on purpose (a
    # floor on the thickness, tested apart); hypothesis found a 3-point one (seed 116636,
    # relative thickness 3e-5) whose ellipse is then 93x the exact one.
    spread = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    assume(spread[1] >= 10.0 * COLLINEAR_THICKNESS * spread[0])
    reference = reference_area(points)
    for method, backend in [*((m, "numpy") for m in ELLIPSE_METHODS), ("fast", "numba")]:
        # The textbook iteration has no away steps and needs many iterations to 1e-3.
        row = minimum_bounding_ellipse(
            points,
            tolerance=1e-3,
            min_semi_axis=1e-9,
            method=method,
            max_iterations=10**5,
            backend=backend,
        )
        assert 1.0 - 1e-6 <= area(row) / reference <= 1.0 + 1e-3 + 1e-8


def cluster_strategy() -> st.SearchStrategy[np.ndarray]:
    """Random clusters including degenerate ones: 1-2 points, duplicates, collinear, far
    away, tiny and large."""
    coordinate = st.floats(-1.0, 1.0, allow_nan=False)
    base = st.lists(st.tuples(coordinate, coordinate), min_size=1, max_size=30)

    @st.composite
    def build(draw: st.DrawFn) -> np.ndarray:
        points = np.array(draw(base), dtype=np.float64)
        kind = draw(st.sampled_from(["plain", "collinear", "duplicates", "thin"]))
        if kind == "collinear":
            points = np.column_stack((points[:, 0], 0.3 * points[:, 0] - 0.1))
        elif kind == "duplicates":
            points = np.repeat(points[:3], 4, axis=0)
        elif kind == "thin":
            points[:, 1] *= 1e-4
        scale = draw(st.sampled_from([1e-3, 0.05, 1.0, 20.0]))
        offset = draw(st.tuples(st.floats(-50, 50), st.floats(-50, 50)))
        return points * scale + np.array(offset)

    return build()


@given(
    clusters=st.lists(cluster_strategy(), min_size=1, max_size=6),
    min_axis=st.sampled_from([1e-4, 0.02, 0.3]),
    max_iterations=st.sampled_from([1, 5, 1000]),
)
@settings(max_examples=200, deadline=None)
def test_every_point_enclosed_and_rows_valid(clusters, min_axis, max_iterations) -> None:
    points, labels = stacked(clusters)
    for method, backend in [*((m, "numpy") for m in ELLIPSE_METHODS), ("fast", "numba")]:
        rows = minimum_bounding_ellipses(
            points,
            labels,
            len(clusters),
            min_semi_axis=min_axis,
            max_iterations=max_iterations,
            backend=backend,
            method=method,
        )
        assert_valid(rows, clusters, min_axis)


@pytest.mark.parametrize("seed", range(4))
def test_batched_equals_per_cluster(scan_of, scene_of, seed) -> None:
    clusters = scan_clusters(scan_of, scene_of, 100 + seed)
    points, labels = stacked(clusters)
    rows = minimum_bounding_ellipses(points, labels, len(clusters))
    single = np.array([minimum_bounding_ellipse(c) for c in clusters])
    np.testing.assert_allclose(rows, single, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_warm_start_gives_the_cold_answer(scan_of, scene_of, seed) -> None:
    clusters = [c for c in scan_clusters(scan_of, scene_of, 200 + seed) if len(c) >= 3]
    points, labels = stacked(clusters)
    tolerance = 1e-3
    cold = minimum_bounding_ellipses(points, labels, len(clusters), tolerance=tolerance)
    # The next scan: the same obstacles, moved a little and re-sampled with new noise.
    rng = np.random.default_rng(seed)
    moved = [c + rng.normal(0, 0.01, 2) + rng.normal(0, 0.003, c.shape) for c in clusters]
    moved_points, _ = stacked(moved)
    prior = cold.copy()
    prior[::3] = np.nan  # some clusters have no track yet
    warm = minimum_bounding_ellipses(
        moved_points, labels, len(clusters), tolerance=tolerance, warm_start=prior
    )
    recold = minimum_bounding_ellipses(moved_points, labels, len(clusters), tolerance=tolerance)
    assert_valid(warm, moved, MIN_AXIS)
    # Rows without a prior start cold: identical to the cold batch.
    np.testing.assert_allclose(warm[::3], recold[::3], rtol=1e-12, atol=1e-12)
    # Both are certified within the tolerance of the minimum, hence of each other.
    ratio = area(warm) / area(recold)
    assert np.all(np.abs(ratio - 1.0) <= tolerance + 1e-8)
    centre_shift = np.linalg.norm(warm[:, :2] - recold[:, :2], axis=1)
    assert np.all(centre_shift <= 0.1 * recold[:, 2])


def test_real_scan_clusters_enclosed_and_near_minimal(real_scans) -> None:
    n_checked = 0
    for scan in real_scans[::25]:
        points = scan.to_points()
        labels = cluster_points(points, 0.15, 3)
        n_clusters = int(labels.max()) + 1
        if n_clusters == 0:
            continue
        clusters = [points[labels == i] for i in range(n_clusters)]
        rows = minimum_bounding_ellipses(points, labels, n_clusters, min_semi_axis=1e-6)
        assert_valid(rows, clusters, 1e-6)
        for row, cluster in zip(rows[:3], clusters[:3], strict=True):
            ratio = area(row) / reference_area(cluster)
            assert 1.0 - 1e-6 <= ratio <= 1.0 + DEFAULT_TOLERANCE + 1e-8
            n_checked += 1
    assert n_checked > 20


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"points": np.zeros((4, 3))}, "points must have shape"),
        ({"points": np.full((4, 2), np.nan)}, "finite"),
        ({"labels": np.zeros(3, dtype=int)}, "labels"),
        ({"labels": np.zeros(4)}, "labels"),
        ({"labels": np.array([0, 0, 2, 2]), "n_clusters": 3}, "cluster 1"),
        ({"labels": np.array([0, 0, 5, 1])}, "labels must lie"),
        ({"n_clusters": -1}, "n_clusters"),
        ({"tolerance": 0.0}, "tolerance"),
        ({"min_semi_axis": 0.0}, "min_semi_axis"),
        ({"method": "welzl"}, "method"),
        ({"warm_start": np.zeros((1, 5))}, "warm_start"),
        ({"max_iterations": 0}, "max_iterations"),
    ],
)
def test_bad_arguments(kwargs: dict, match: str) -> None:
    arguments = {
        "points": np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [3.0, 3.0]]),
        "labels": np.array([0, 0, 1, 1]),
        "n_clusters": 2,
    }
    arguments.update(kwargs)
    with pytest.raises(ValueError, match=match):
        minimum_bounding_ellipses(**arguments)


def test_no_clusters_and_noise_only() -> None:
    assert minimum_bounding_ellipses(np.zeros((3, 2)), np.full(3, -1), 0).shape == (0, 5)
