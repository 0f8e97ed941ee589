"""The batched Kalman filter against filterpy's KalmanFilter, and the ellipse algebra."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from zcbf_gym.perception import kalman


def _filterpy_filter(x0: np.ndarray, P0: np.ndarray) -> KalmanFilter:
    kf = KalmanFilter(dim_x=kalman.STATE_DIM, dim_z=kalman.MEASUREMENT_DIM)
    kf.x = x0.reshape(-1, 1).copy()
    kf.P = P0.copy()
    kf.H = kalman.measurement_matrix()
    return kf


def _random_covariance(rng: np.random.Generator, dim: int) -> np.ndarray:
    A = rng.normal(size=(dim, dim))
    return A @ A.T + dim * np.eye(dim)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_batched_filter_matches_filterpy_on_random_sequences(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, steps = 6, 40
    x = rng.normal(size=(n, kalman.STATE_DIM))
    P = np.stack([_random_covariance(rng, kalman.STATE_DIM) for _ in range(n)])
    filters = [_filterpy_filter(x[i], P[i]) for i in range(n)]
    for _ in range(steps):
        dt = rng.uniform(0.02, 0.3)
        F = kalman.transition_matrix(dt)
        Q = kalman.process_noise(dt, *rng.uniform(0.01, 3.0, size=3))
        x, P = kalman.batch_predict(x, P, F, Q)
        for kf in filters:
            kf.predict(F=F, Q=Q)
        z = x[:, kalman.MEASURED] + rng.normal(scale=0.3, size=(n, kalman.MEASUREMENT_DIM))
        R = np.stack([_random_covariance(rng, kalman.MEASUREMENT_DIM) * 0.01 for _ in range(n)])
        updated = rng.random(n) < 0.7  # some tracks miss their detection: predict only
        x[updated], P[updated] = kalman.batch_update(x[updated], P[updated], z[updated], R[updated])
        for i in np.flatnonzero(updated):
            filters[i].update(z[i], R=R[i])
    for i, kf in enumerate(filters):
        np.testing.assert_allclose(x[i], kf.x[:, 0], rtol=0, atol=1e-10)
        np.testing.assert_allclose(P[i], kf.P, rtol=0, atol=1e-10)


def test_transition_is_exact_for_constant_acceleration() -> None:
    p0, v0, acc = np.array([1.0, -2.0]), np.array([0.5, 0.3]), np.array([-0.2, 0.1])
    x = np.concatenate((p0, v0, acc, [0.4, 0.2, 0.3]))[None, :]
    states = kalman.predict_horizon(x, kalman.transition_matrix(0.1), steps=15)
    for k in range(15):
        t = 0.1 * (k + 1)
        np.testing.assert_allclose(states[0, k, :2], p0 + v0 * t + 0.5 * acc * t * t, atol=1e-12)
        np.testing.assert_allclose(states[0, k, 2:4], v0 + acc * t, atol=1e-12)
        np.testing.assert_allclose(states[0, k, 6:], [0.4, 0.2, 0.3], atol=0)


def test_process_noise_is_symmetric_positive_semidefinite_and_grows_with_dt() -> None:
    small = kalman.process_noise(0.05, 1.0, 0.01, 0.1)
    large = kalman.process_noise(0.2, 1.0, 0.01, 0.1)
    for Q in (small, large):
        np.testing.assert_allclose(Q, Q.T, atol=0)
        assert np.linalg.eigvalsh(Q).min() > -1e-15
    assert np.all(np.diag(large) > np.diag(small))


def test_wrap_half_pi_range_and_periodicity() -> None:
    angles = np.linspace(-10, 10, 2001)
    wrapped = kalman.wrap_half_pi(angles)
    assert np.all(wrapped > -np.pi / 2) and np.all(wrapped <= np.pi / 2)
    np.testing.assert_allclose(np.cos(2 * wrapped), np.cos(2 * angles), atol=1e-12)
    assert kalman.wrap_half_pi(-np.pi / 2) == pytest.approx(np.pi / 2)


def _same_ellipse(e1: np.ndarray, e2: np.ndarray) -> bool:
    """Compare two [a, b, theta] by their quadratic forms (representation-free)."""

    def form(a: float, b: float, theta: float) -> np.ndarray:
        rot = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
        return rot @ np.diag([a**2, b**2]) @ rot.T

    return np.allclose(form(*e1), form(*e2), atol=1e-12)


def test_align_measurements_wraps_angle_and_swaps_axes_to_the_closest_form() -> None:
    pred = np.zeros((3, kalman.STATE_DIM))
    pred[:, 6:] = [[0.5, 0.2, 1.5], [0.5, 0.2, 0.1], [0.30, 0.29, 0.0]]
    z = np.array(
        [
            [0.0, 0.0, 0.5, 0.2, -1.5],  # same ellipse, theta across the +-pi/2 seam
            [0.0, 0.0, 0.5, 0.2, 0.2 + np.pi],  # theta off by pi
            [0.0, 0.0, 0.30, 0.29, np.pi / 2],  # near-circle with the axes labelled swapped
        ]
    )
    R = kalman.measurement_noise(z, 0.02, 0.03, 0.1)
    aligned = kalman.align_measurements(z, pred, R)
    np.testing.assert_allclose(aligned[0, 2:], [0.5, 0.2, np.pi - 1.5], atol=1e-12)
    np.testing.assert_allclose(aligned[1, 2:], [0.5, 0.2, 0.2], atol=1e-12)
    # [b, a, theta + pi/2] with theta + pi/2 = pi, wrapped next to the predicted 0.
    np.testing.assert_allclose(aligned[2, 2:], [0.29, 0.30, 0.0], atol=1e-12)
    for i in range(3):
        assert _same_ellipse(aligned[i, 2:], z[i, 2:])
        np.testing.assert_array_equal(aligned[i, :2], z[i, :2])


def test_measurement_noise_inflates_orientation_variance_for_circles() -> None:
    ellipses = np.array([[0, 0, 0.5, 0.1, 0], [0, 0, 0.3, 0.3, 0]], dtype=float)
    R = kalman.measurement_noise(ellipses, 0.02, 0.03, 0.1)
    assert R[0, 4, 4] < 0.02
    assert R[1, 4, 4] > 1e6


def test_canonical_ellipses_orders_axes_and_wraps_angle() -> None:
    shape = np.array([[0.2, 0.5, 0.3], [0.5, 0.2, 4.0], [0.01, 0.001, 0.0]])
    out = kalman.canonical_ellipses(shape, min_semi_axis=0.05)
    assert np.all(out[:, 0] >= out[:, 1])
    assert np.all((out[:, 2] > -np.pi / 2) & (out[:, 2] <= np.pi / 2))
    assert _same_ellipse(out[0], shape[0]) and _same_ellipse(out[1], shape[1])
    np.testing.assert_allclose(out[2, :2], [0.05, 0.05])


@pytest.mark.parametrize("seed", [0, 1])
def test_velocity_measurement_model_matches_filterpy(seed: int) -> None:
    """The 7-dim model (ellipse + registered mean velocity) through the dense update."""
    rng = np.random.default_rng(seed)
    n, steps = 5, 30
    x = rng.normal(size=(n, kalman.STATE_DIM))
    P = np.stack([_random_covariance(rng, kalman.STATE_DIM) for _ in range(n)])
    filters = [_filterpy_filter(x[i], P[i]) for i in range(n)]
    dim = kalman.VELOCITY_MEASUREMENT_DIM
    for _ in range(steps):
        dt = rng.uniform(0.05, 0.2)
        F, Q = kalman.transition_matrix(dt), kalman.process_noise(dt, 0.5, 0.01, 0.1)
        H = kalman.measurement_matrix(dt)
        x, P = kalman.batch_predict(x, P, F, Q)
        z = x @ H.T + rng.normal(scale=0.2, size=(n, dim))
        R = np.stack([_random_covariance(rng, dim) * 0.01 for _ in range(n)])
        x, P = kalman.batch_update(x, P, z, R, H)
        for i, kf in enumerate(filters):
            kf.predict(F=F, Q=Q)
            # filterpy reshapes z to a column only when it uses its own H.
            kf.update(z[i].reshape(-1, 1), R=R[i], H=H)
    for i, kf in enumerate(filters):
        np.testing.assert_allclose(x[i], kf.x[:, 0], rtol=0, atol=1e-10)
        np.testing.assert_allclose(P[i], kf.P, rtol=0, atol=1e-10)


def test_velocity_rows_measure_the_mean_velocity_over_the_period() -> None:
    p0, v0, acc = np.array([1.0, -2.0]), np.array([0.5, 0.3]), np.array([-0.2, 0.4])
    T = 0.1
    state = np.concatenate((p0, v0, acc, [0.4, 0.2, 0.3]))
    earlier = p0 - v0 * T + 0.5 * acc * T * T  # the centre T seconds before
    z = kalman.measurement_matrix(T) @ state
    np.testing.assert_allclose(z[5:], (p0 - earlier) / T, atol=1e-12)
    np.testing.assert_array_equal(kalman.measurement_matrix(T)[:5], kalman.measurement_matrix())
