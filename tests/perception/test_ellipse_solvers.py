"""Building blocks of the ellipse solvers against numpy's dense linear algebra."""

from __future__ import annotations

import numpy as np
import pytest

from zcbf_gym.perception import ellipse_solvers as solvers


def random_design(seed: int, k: int = 6, n: int = 9) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    x, y = rng.normal(size=(k, n)), rng.normal(size=(k, n)) * rng.uniform(0.01, 1.0, (k, 1))
    weights = rng.random((k, n))
    weights /= weights.sum(axis=1, keepdims=True)
    lifted = np.stack((x, y, np.ones_like(x)), axis=2)
    return x, y, weights, lifted


@pytest.mark.parametrize("seed", range(5))
def test_inverse_moment_and_values_match_dense_algebra(seed: int) -> None:
    x, y, weights, lifted = random_design(seed)
    features = solvers.quadratic_features(x, y)
    raw = solvers.raw_moments(weights, features)
    moment = np.einsum("kp,kpi,kpj->kij", weights, lifted, lifted)
    np.testing.assert_allclose(raw[:, 5], 1.0)
    inverse = np.linalg.inv(moment)
    upper = inverse.reshape(-1, 9)[:, [0, 1, 4, 2, 5, 8]]
    np.testing.assert_allclose(solvers.inverse_moment(raw), upper, rtol=1e-9, atol=1e-9)
    expected = np.einsum("kpi,kij,kpj->kp", lifted, inverse, lifted)
    got = solvers.values(features, solvers.inverse_moment(raw))
    np.testing.assert_allclose(got, expected, rtol=1e-9)
    cx, cy, sxx, sxy, syy = solvers.scatter(raw)
    centre = np.einsum("kp,kpi->ki", weights, lifted[..., :2])
    np.testing.assert_allclose(np.column_stack((cx, cy)), centre, atol=1e-12)
    offset = lifted[..., :2] - centre[:, None]
    spread = np.einsum("kp,kpi,kpj->kij", weights, offset, offset)
    np.testing.assert_allclose(np.column_stack((sxx, sxy, syy)), spread[:, [0, 0, 1], [0, 1, 1]])


def test_inverse_moment_of_collinear_weights_is_finite() -> None:
    x = np.array([[0.0, 0.5, 1.0]])
    raw = solvers.raw_moments(np.full((1, 3), 1 / 3), solvers.quadratic_features(x, 2 * x))
    assert np.all(np.isfinite(solvers.inverse_moment(raw)))


@pytest.mark.parametrize("seed", range(5))
def test_eigen_2x2_matches_eigh(seed: int) -> None:
    rng = np.random.default_rng(seed)
    half = rng.normal(size=(20, 2, 2))
    matrix = half @ half.transpose(0, 2, 1)
    larger, smaller, theta = solvers.eigen_2x2(matrix[:, 0, 0], matrix[:, 0, 1], matrix[:, 1, 1])
    eigenvalues, eigenvectors = np.linalg.eigh(matrix)
    np.testing.assert_allclose(larger, eigenvalues[:, 1], rtol=1e-10)
    np.testing.assert_allclose(smaller, eigenvalues[:, 0], rtol=1e-8, atol=1e-12)
    assert np.all((theta > -np.pi / 2) & (theta <= np.pi / 2))
    direction = np.column_stack((np.cos(theta), np.sin(theta)))
    assert np.all(np.abs(np.einsum("ki,ki->k", direction, eigenvectors[:, :, 1])) > 1 - 1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_active_set_newton_certifies_and_matches_todd_yildirim(seed: int) -> None:
    x, y, _, lifted = random_design(seed, k=5, n=40)
    features = solvers.quadratic_features(x, y)
    start = np.tile(np.arange(solvers.SUPPORT_SLOTS) % 4, (5, 1))
    start[:, :4] = np.column_stack((x.argmax(1), x.argmin(1), y.argmax(1), y.argmin(1)))
    weights = np.zeros((5, solvers.SUPPORT_SLOTS))
    weights[:, :4] = 0.25
    tolerance = 1e-6
    raw, largest, rounds = solvers.active_set_newton(
        features, lifted, start, weights, tolerance, 1000
    )
    assert 1 <= rounds < 1000
    # The returned maximum is the certificate of the returned moments.
    np.testing.assert_allclose(
        largest, solvers.values(features, solvers.inverse_moment(raw)).max(axis=1)
    )
    assert np.all(largest <= 3.0 + 2.0 * tolerance)
    ty_weights, _ = solvers.todd_yildirim(lifted, np.full(x.shape, 1 / 40), tolerance, 10**5)
    ty_raw = solvers.raw_moments(ty_weights, features)

    def log_det(raw_moments: np.ndarray) -> np.ndarray:
        _, _, sxx, sxy, syy = solvers.scatter(raw_moments)
        return np.log(sxx * syy - sxy * sxy)

    # Both within 1e-6 of the same optimum of log det X(u) = log det S.
    np.testing.assert_allclose(log_det(raw), log_det(ty_raw), atol=1e-5)


def test_active_set_newton_round_cap_and_start_newton_steps() -> None:
    x, y, _, lifted = random_design(7, k=3, n=30)
    features = solvers.quadratic_features(x, y)
    start = np.tile(np.array([0, 1, 2, 3, 0, 0, 0, 0]), (3, 1))
    weights = np.tile(np.array([0.25, 0.25, 0.25, 0.25, 0, 0, 0, 0]), (3, 1))
    _, _, rounds = solvers.active_set_newton(features, lifted, start, weights, 1e-9, 2)
    assert rounds == 2
    # With or without Newton steps on the start face: certified, same optimum of log det.
    for steps in (0, 1, 3):
        raw, largest, _ = solvers.active_set_newton(
            features, lifted, start, weights, 1e-6, 100, start_newton_steps=steps
        )
        assert np.all(largest <= 3.0 + 2e-6)
        _, _, sxx, sxy, syy = solvers.scatter(raw)
        log_det = np.log(sxx * syy - sxy * sxy)
        if steps == 0:
            reference = log_det
        np.testing.assert_allclose(log_det, reference, atol=1e-5)


def test_start_newton_step_certifies_a_triangle_without_a_round() -> None:
    # Three points: the start face is the support, one Newton step from the extreme-point
    # start (one point weighted twice) reaches the Steiner weights 1/3.
    x = np.array([[0.0, 1.0, 0.3]])
    y = np.array([[0.0, 0.1, 0.8]])
    features = solvers.quadratic_features(x, y)
    lifted = np.stack((x, y, np.ones_like(x)), axis=2)
    start = np.array([[0, 1, 2, 0, 0, 0, 0, 0]])
    weights = np.array([[0.5, 0.25, 0.25, 0, 0, 0, 0, 0]])
    _, largest, rounds = solvers.active_set_newton(features, lifted, start, weights, 1e-6, 10)
    assert rounds == 0 and largest[0] <= 3.0 + 2e-6


def test_lifted_features_equal_quadratic_features() -> None:
    x, y, _, lifted = random_design(3)
    np.testing.assert_array_equal(solvers.lifted_features(lifted), solvers.quadratic_features(x, y))
