"""The compiled ellipse kernel against the numpy reference, and the caps that bound it."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zcbf_gym.perception import LocalPerception, PerceptionConfig
from zcbf_gym.perception import ellipse_solvers as solvers
from zcbf_gym.perception.clustering import cluster_points
from zcbf_gym.perception.ellipse import (
    STATUS_CERTIFIED,
    STATUS_EXACT_CAP,
    STATUS_ITERATION_CAP,
    ellipse_values,
    fit_ellipses,
)
from zcbf_gym.perception.kernels import ellipse as kernels

DEFAULTS = {"tolerance": 1e-3, "min_semi_axis": 0.03}


def both(points: np.ndarray, labels: np.ndarray, k: int, **kwargs) -> tuple:
    options = {**DEFAULTS, **kwargs}
    compiled = fit_ellipses(points, labels, k, backend="numba", **options)
    reference = fit_ellipses(points, labels, k, backend="numpy", **options)
    return compiled, reference


def assert_same(compiled: tuple, reference: tuple) -> None:
    """Same status; centres and semi-axes within 1e-9 (relative for far clusters); the
    angle within 1e-9 where it is defined (a clearly non-circular ellipse)."""
    (rows, status), (expected, expected_status) = compiled, reference
    np.testing.assert_array_equal(status, expected_status)
    np.testing.assert_allclose(rows[:, :4], expected[:, :4], rtol=1e-12, atol=1e-9)
    defined = expected[:, 3] < (1.0 - 1e-6) * expected[:, 2]
    turn = np.angle(np.exp(2j * (rows[defined, 4] - expected[defined, 4]))) / 2
    np.testing.assert_allclose(turn, 0.0, atol=1e-9)


def assert_enclosed(rows: np.ndarray, points: np.ndarray, labels: np.ndarray, floor: float):
    assert np.all(np.isfinite(rows))
    assert np.all(rows[:, 2] >= rows[:, 3]) and np.all(rows[:, 3] >= floor)
    member = labels >= 0
    values = ellipse_values(rows[labels[member]], points[member][:, None, :])
    assert values.max(initial=0.0) <= 1.0


def stacked(clusters: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    labels = np.repeat(np.arange(len(clusters)), [len(c) for c in clusters])
    return np.vstack(clusters), labels


def scan(scan_of, scene_of, seed: int, n_obstacles: int = 20) -> tuple:
    rng = np.random.default_rng(seed)
    pose = (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-np.pi, np.pi))
    points = scan_of(scene_of(rng, n_obstacles, pose), pose, noise_std=0.01, rng=rng)
    points = points.to_points(pose)
    labels = cluster_points(points, 0.15, 3)
    return points, labels, int(labels.max()) + 1


@pytest.mark.parametrize("seed", range(12))
def test_matches_reference_on_scan_clusters(scan_of, scene_of, seed) -> None:
    points, labels, k = scan(scan_of, scene_of, seed)
    compiled, reference = both(points, labels, k)
    assert_same(compiled, reference)
    assert np.all(compiled[1] == STATUS_CERTIFIED)
    assert_enclosed(compiled[0], points, labels, 0.03)


def cluster_strategy() -> st.SearchStrategy[np.ndarray]:
    """Clusters of 1-40 points: plain, collinear, duplicated, thin, on a circle; at
    scales from 1e-7 m to 20 m and up to 1e6 m from the origin."""
    coordinate = st.floats(-1.0, 1.0, allow_nan=False)
    base = st.lists(st.tuples(coordinate, coordinate), min_size=1, max_size=40)

    @st.composite
    def build(draw: st.DrawFn) -> np.ndarray:
        points = np.array(draw(base), dtype=np.float64)
        kind = draw(st.sampled_from(["plain", "collinear", "duplicates", "thin", "circle"]))
        if kind == "collinear":
            points = np.column_stack((points[:, 0], 0.3 * points[:, 0] - 0.1))
        elif kind == "duplicates":
            points = np.repeat(points[:3], 4, axis=0)
        elif kind == "thin":
            points[:, 1] *= 1e-4
        elif kind == "circle":
            phi = np.linspace(0.0, 2.0 * np.pi, len(points) + 2, endpoint=False)
            points = np.column_stack((np.cos(phi), np.sin(phi)))
        scale = draw(st.sampled_from([1e-7, 1e-3, 0.05, 1.0, 20.0]))
        offset = draw(st.sampled_from([0.0, 3.0, 1e3, 1e6]))
        angle = draw(st.floats(-np.pi, np.pi))
        return points * scale + offset * np.array([np.cos(angle), np.sin(angle)])

    return build()


@given(
    clusters=st.lists(cluster_strategy(), min_size=1, max_size=6),
    min_axis=st.sampled_from([1e-9, 0.02, 0.3]),
    max_iterations=st.sampled_from([1, 3, 50]),
    max_exact=st.sampled_from([None, 0, 2]),
)
@settings(max_examples=150, deadline=None)
def test_pathological_clusters_match_reference_and_are_enclosed(
    clusters, min_axis, max_iterations, max_exact
) -> None:
    points, labels = stacked(clusters)
    options = {"min_semi_axis": min_axis, "max_iterations": max_iterations}
    compiled, reference = both(points, labels, len(clusters), max_exact=max_exact, **options)
    assert_enclosed(compiled[0], points, labels, min_axis)
    assert_enclosed(reference[0], points, labels, min_axis)
    assert_same(compiled, reference)


def test_exact_cap_keeps_the_largest_clusters_and_encloses_the_rest(scan_of, scene_of) -> None:
    points, labels, k = scan(scan_of, scene_of, 7, n_obstacles=30)
    counts = np.bincount(labels[labels >= 0])
    compiled, reference = both(points, labels, k, max_exact=5)
    assert_same(compiled, reference)
    rows, status = compiled
    exact = status == STATUS_CERTIFIED
    assert exact.sum() == 5 and np.all(status[~exact] == STATUS_EXACT_CAP)
    assert counts[exact].min() >= counts[~exact].max()
    assert_enclosed(rows, points, labels, 0.03)
    uncapped = fit_ellipses(points, labels, k, **DEFAULTS)[0]
    np.testing.assert_array_equal(rows[exact], uncapped[exact])
    # The fallback is an enclosing ellipse, so never smaller than the minimum one.
    assert np.all(rows[:, 2] * rows[:, 3] >= uncapped[:, 2] * uncapped[:, 3] * (1 - 1e-3))


def test_ties_at_the_exact_cap_go_to_the_lower_label() -> None:
    counts = np.array([3, 5, 3, 3, 5])
    for exact in (kernels.exact_clusters(counts, 3), solvers.exact_clusters(counts, 3)):
        np.testing.assert_array_equal(exact, [True, True, False, False, True])
    assert kernels.exact_clusters(np.array([1, 2]), -1).all()
    assert solvers.exact_clusters(np.array([1, 2]), None).all()
    assert not solvers.exact_clusters(np.array([1, 2]), 0).any()
    assert not kernels.exact_clusters(np.array([1, 2]), 0).any()


def test_iteration_cap_rescales_the_certificate_ellipse(scan_of, scene_of) -> None:
    points, labels, k = scan(scan_of, scene_of, 3)
    compiled, reference = both(points, labels, k, max_iterations=1, tolerance=1e-9)
    assert_same(compiled, reference)
    rows, status = compiled
    assert np.any(status == STATUS_ITERATION_CAP)
    assert set(np.unique(status)) <= {STATUS_CERTIFIED, STATUS_ITERATION_CAP}
    assert_enclosed(rows, points, labels, 0.03)


@pytest.mark.parametrize("beams", [4000, 20000])
def test_huge_numbers_of_clusters_are_enclosed(beams: int) -> None:
    rng = np.random.default_rng(beams)
    points = rng.uniform(-10.0, 10.0, (beams, 2))
    labels = cluster_points(points, 0.15, 1)
    k = int(labels.max()) + 1
    compiled, reference = both(points, labels, k, max_exact=64, max_iterations=50)
    assert k > 1000
    assert np.count_nonzero(compiled[1] == STATUS_EXACT_CAP) == k - 64
    assert_same(compiled, reference)
    assert_enclosed(compiled[0], points, labels, 0.03)


def test_noise_labels_and_no_clusters() -> None:
    points = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [5.0, 5.0]])
    labels = np.array([0, 0, 0, -1])
    assert_same(*both(points, labels, 1))
    rows, status = fit_ellipses(points, np.full(4, -1), 0)
    assert rows.shape == (0, 5) and status.shape == (0,)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"max_exact": -1}, ValueError, "max_exact must be an int >= 0"),
        ({"max_exact": 1.5}, TypeError, "max_exact must be an int >= 0"),
        ({"backend": "cuda"}, ValueError, "backend"),
        ({"labels": np.array([0, 0, 2, 2]), "n_clusters": 3}, ValueError, "cluster 1"),
        ({"points": np.full((4, 2), np.inf)}, ValueError, "finite"),
    ],
)
def test_bad_arguments(kwargs: dict, error: type, match: str) -> None:
    arguments = {
        "points": np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [3.0, 3.0]]),
        "labels": np.array([0, 0, 1, 1]),
        "n_clusters": 2,
        "backend": "numba",
    }
    arguments.update(kwargs)
    with pytest.raises(error, match=match):
        fit_ellipses(**arguments)


def bag_cases(real_scans: list, step: int) -> list:
    cases = []
    for recorded in real_scans[::step]:
        points = recorded.to_points()
        labels = cluster_points(points, 0.15, 3)
        if labels.max(initial=-1) >= 0:
            cases.append((points, labels, int(labels.max()) + 1))
    return cases


def test_matches_reference_on_recorded_scans(real_scans) -> None:
    for points, labels, k in bag_cases(real_scans, 20):
        compiled, reference = both(points, labels, k)
        assert_same(compiled, reference)
        assert_enclosed(compiled[0], points, labels, 0.03)


@pytest.mark.slow
def test_matches_reference_on_every_recorded_scan(real_scans) -> None:
    for points, labels, k in bag_cases(real_scans, 1):
        compiled, reference = both(points, labels, k)
        assert_same(compiled, reference)
        assert_enclosed(compiled[0], points, labels, 0.03)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_pipeline_reports_the_fallbacks(scan_of, scene_of, backend: str) -> None:
    rng = np.random.default_rng(5)
    pose = np.array([0.5, -0.2, 0.3])
    recorded = scan_of(scene_of(rng, 20, pose), pose, noise_std=0.01, rng=rng)
    config = PerceptionConfig(backend=backend, max_exact_ellipses=2, ellipse_max_iterations=1)
    diagnostics = LocalPerception(config).update(recorded, pose, 0.0).diagnostics
    assert diagnostics["n_clusters"] > 2
    assert diagnostics["n_ellipse_capped"] == diagnostics["n_clusters"] - 2
    assert diagnostics["n_ellipse_fallback"] == (
        diagnostics["n_ellipse_capped"] + diagnostics["n_ellipse_unconverged"]
    )
    assert diagnostics["n_ellipse_failed"] == 0
    default = LocalPerception(PerceptionConfig(backend=backend)).update(recorded, pose, 0.0)
    assert default.diagnostics["n_ellipse_fallback"] == 0


@pytest.mark.parametrize(
    ("field", "value", "error"),
    [
        ("max_exact_ellipses", -1, ValueError),
        ("max_exact_ellipses", 2.5, TypeError),
        ("ellipse_max_iterations", 0, ValueError),
        ("ellipse_max_iterations", True, TypeError),
    ],
)
def test_config_caps_are_validated(field: str, value, error: type) -> None:
    with pytest.raises(error, match=field):
        PerceptionConfig(**{field: value})


def test_one_compiled_signature_whatever_the_input_layout() -> None:
    wide = np.random.default_rng(0).normal(size=(30, 3))
    labels = np.repeat(np.arange(3), 10).astype(np.int32)
    fit_ellipses(wide[:, :2], labels, 3)  # a strided view and int32 labels
    fit_ellipses(np.ascontiguousarray(wide[:, :2]), labels.astype(np.int64), 3)
    assert len(kernels.fit_ellipses.signatures) == 1
