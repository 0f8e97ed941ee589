"""The compiled Kalman predict/update against the numpy reference and filterpy."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from zcbf_gym.perception import kalman
from zcbf_gym.perception.config import PerceptionConfig
from zcbf_gym.perception.kernels import kalman as kernels
from zcbf_gym.perception.track_filter import TrackFilters


def _random_ellipses(rng: np.random.Generator, n: int) -> np.ndarray:
    ellipses = np.column_stack(
        (
            rng.uniform(-3, 3, (n, 2)),
            rng.uniform(0.05, 0.5, (n, 2)),  # a < b happens: the kernel must swap too
            rng.uniform(-np.pi, np.pi, n),
        )
    )
    ellipses[::4, 3] = ellipses[::4, 2]  # circles: the orientation variance blows up
    return ellipses


def test_wrap_half_pi_matches_the_reference_at_the_edges() -> None:
    angles = np.concatenate(
        (np.pi / 2 * np.arange(-9, 10), np.linspace(-20, 20, 401), [1e-17, -1e-17, 1e6])
    )
    expected = kalman.wrap_half_pi(angles)
    found = np.array([kernels.wrap_half_pi(a) for a in angles])
    np.testing.assert_array_equal(found, expected)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_filters_match_the_reference_with_mixed_velocity_rows(seed: int) -> None:
    rng = np.random.default_rng(seed)
    filters = {b: TrackFilters(PerceptionConfig(backend=b)) for b in ("numba", "numpy")}
    n = 8
    start = _random_ellipses(rng, n)
    velocity0 = rng.normal(scale=0.3, size=(n, 2))
    for f in filters.values():
        f.append(n)
        f.start(np.arange(n), start, velocity0)
    for step in range(60):
        dt = 0.1 + rng.choice([0.0, 1e-12, 0.05])  # the model cache is exercised too
        rows = np.flatnonzero(rng.random(n) < 0.9)
        shifts = {b: f.predict(rows, dt) for b, f in filters.items()}
        np.testing.assert_allclose(shifts["numba"], shifts["numpy"], rtol=0, atol=1e-12)
        measured = filters["numpy"].x[rows][:, kalman.MEASURED] + rng.normal(
            scale=0.05, size=(rows.shape[0], 5)
        )
        measured[:, 4] += rng.choice([0.0, np.pi, np.pi / 2], size=rows.shape[0])
        swap = rng.random(rows.shape[0]) < 0.3
        measured[swap, 2:4] = measured[swap, 3:1:-1]
        measured[:, 2:4] = np.abs(measured[:, 2:4])
        velocity = rng.normal(scale=0.3, size=(rows.shape[0], 2))
        root = rng.normal(scale=0.05, size=(rows.shape[0], 2, 2))
        covariance = root @ root.transpose(0, 2, 1) + 1e-4 * np.eye(2)
        use = rng.random(rows.shape[0]) < [0.0, 0.5, 1.0][step % 3]
        if step % 7 == 6:
            use = np.zeros(0, dtype=bool)  # velocity registration off
        for f in filters.values():
            f.update(rows, measured, dt, velocity, covariance, use)
        a, b = filters["numba"], filters["numpy"]
        np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.P, b.P, rtol=0, atol=1e-12)
        if step == 30:
            for f in filters.values():
                f.stop(np.array([0]))
                f.start(np.array([0]), start[:1], velocity0[:1])


@pytest.mark.parametrize("seed", [3, 4])
def test_kernels_match_filterpy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, c = 5, PerceptionConfig()
    x = np.zeros((n, kalman.STATE_DIM))
    x[:, kalman.MEASURED] = _random_ellipses(rng, n)
    x[:, 2:4] = rng.normal(scale=0.5, size=(n, 2))
    P = np.tile(np.diag(rng.uniform(0.01, 0.2, kalman.STATE_DIM)), (n, 1, 1))
    references = []
    for i in range(n):
        kf = KalmanFilter(dim_x=kalman.STATE_DIM, dim_z=kalman.MEASUREMENT_DIM)
        kf.x, kf.P = x[i].reshape(-1, 1).copy(), P[i].copy()
        kf.H = kalman.measurement_matrix()
        references.append(kf)
    rows, no_velocity = np.arange(n), np.zeros(n, dtype=bool)
    stds = (c.center_measurement_std, c.shape_measurement_std, c.angle_measurement_std)
    for _ in range(30):
        dt = rng.uniform(0.05, 0.2)
        F = kalman.transition_matrix(dt)
        Q = kalman.process_noise(dt, c.jerk_noise, c.shape_noise, c.angle_noise)
        before = x[:, :2].copy()
        centers = before.copy()
        shifts = kernels.predict_rows(x, P, rows, F, Q, centers)
        np.testing.assert_array_equal(centers, before + shifts)  # moved in the same call
        z = x[:, kalman.MEASURED] + rng.normal(scale=0.03, size=(n, 5))
        R = kalman.measurement_noise(z, *stds)
        aligned = kalman.align_measurements(z, x, R)
        kernels.update_rows(
            x, P, rows, z, np.zeros((n, 2)), np.zeros((n, 2, 2)), no_velocity, F, *stds
        )
        for i, kf in enumerate(references):
            kf.predict(F=F, Q=Q)
            kf.update(aligned[i], R=R[i])
            kf.x[8, 0] = kalman.wrap_half_pi(kf.x[8, 0])
    for i, kf in enumerate(references):
        np.testing.assert_allclose(x[i], kf.x[:, 0], rtol=0, atol=1e-10)
        np.testing.assert_allclose(P[i], kf.P, rtol=0, atol=1e-10)


def test_horizon_matches_the_reference_and_holds_static_rows() -> None:
    rng = np.random.default_rng(5)
    n, steps, dt = 6, 12, 0.1
    x = rng.normal(size=(n, kalman.STATE_DIM))
    ellipses = _random_ellipses(rng, n)
    dynamic = np.array([True, False, True, True, False, True])
    found = kernels.horizon_ellipses(ellipses, dynamic, x, kalman.transition_matrix(dt), steps)
    states = kalman.predict_horizon(x[dynamic], kalman.transition_matrix(dt), steps)
    expected = np.repeat(ellipses[:, None, :], steps, axis=1)
    expected[dynamic, :, :2] += states[:, :, :2] - x[dynamic, None, :2]
    np.testing.assert_allclose(found, expected, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(found[~dynamic], expected[~dynamic])
    assert kernels.horizon_ellipses(ellipses, dynamic, x, np.eye(9), 0).shape == (n, 0, 5)
