"""Batched Kalman filter for ellipse tracks (step 5 of Algorithm 1).

State of one track: ``[x, y, vx, vy, ax, ay, a, b, theta]`` (constant acceleration for the
centre, constant shape), measurement ``[x, y, a, b, theta]`` -- the paper's model -- or,
when the track's points could be registered onto the previous scan
(:mod:`zcbf_gym.perception.registration`), ``[x, y, a, b, theta, u_x, u_y]`` with ``u``
the mean velocity over the last scan period ``T``, ``u = (x(t) - x(t - T)) / T =
v - a T / 2`` in the constant-acceleration model (:func:`measurement_matrix` with ``T``).

Why not one ``filterpy.kalman.KalmanFilter`` per track: its predict + update costs ~18 us
per track (Python overhead, ``deepcopy`` of every measurement), 0.36 ms for 20 obstacles,
a third of the whole perception budget. The functions here run the same equations
(filterpy's, including its Joseph-form covariance update) on all tracks in one numpy call:
``tests/perception/test_kalman.py`` checks that they match ``filterpy`` to 1e-10 on random
sequences, and ``scripts/benchmark_perception.py`` prints both timings ("kalman" lines).
The model matrices themselves come from ``filterpy.common``.

Orientation and the a/b ambiguity: an ellipse ``[a, b, theta]`` equals ``[b, a, theta +
pi/2]`` and ``theta`` is pi-periodic, so a raw innovation can be off by pi (or pi/2 with
the axes swapped) although the ellipse barely changed. :func:`align_measurements` rewrites
each measurement into the equivalent form closest to the prediction (theta innovation
wrapped to ``(-pi/2, pi/2]``; axes swapped when that is closer in the normalised metric)
before the update. The state may therefore hold ``a < b`` or theta outside
``(-pi/2, pi/2]``; :func:`canonical_ellipses` maps it back for output. For a near-circular
ellipse the measured orientation is arbitrary: :func:`measurement_noise` inflates its
variance by ``(shape_std / (a - b))^2`` so that the filter all but ignores it.
"""

from __future__ import annotations

import numpy as np
from filterpy.common import Q_continuous_white_noise

STATE_DIM = 9
MEASUREMENT_DIM = 5
#: Measurement size with the registered mean velocity appended.
VELOCITY_MEASUREMENT_DIM = 7
#: State indices that are measured: x, y, a, b, theta.
MEASURED = np.array([0, 1, 6, 7, 8])
_EYE = np.eye(STATE_DIM)
_DIAGONAL = np.arange(MEASUREMENT_DIM)
_SWAPPED = np.array([0, 1, 3, 2, 4])  # [x, y, b, a, theta]


def wrap_half_pi(angle: np.ndarray | float) -> np.ndarray:
    """Wrap angles [rad] to ``(-pi/2, pi/2]`` (ellipse orientations are pi-periodic)."""
    return np.pi / 2 - np.mod(np.pi / 2 - np.asarray(angle, dtype=np.float64), np.pi)


def measurement_matrix(velocity_period: float | None = None) -> np.ndarray:
    """``H``: (5, 9) selecting ``[x, y, a, b, theta]`` from the state, or (7, 9) with two
    more rows for the mean velocity ``v - a T / 2`` over ``T = velocity_period`` [s]."""
    rows = MEASUREMENT_DIM if velocity_period is None else VELOCITY_MEASUREMENT_DIM
    H = np.zeros((rows, STATE_DIM))
    H[np.arange(MEASUREMENT_DIM), MEASURED] = 1.0
    if velocity_period is not None:
        for axis in range(2):
            H[MEASUREMENT_DIM + axis, 2 + axis] = 1.0
            H[MEASUREMENT_DIM + axis, 4 + axis] = -0.5 * velocity_period
    return H


def transition_matrix(dt: float) -> np.ndarray:
    """``F`` (9, 9) of the constant-acceleration centre and constant shape over ``dt`` [s]."""
    F = np.eye(STATE_DIM)
    for axis in range(2):
        F[axis, 2 + axis] = dt
        F[axis, 4 + axis] = 0.5 * dt * dt
        F[2 + axis, 4 + axis] = dt
    return F


def process_noise(
    dt: float, jerk_noise: float, shape_noise: float, angle_noise: float
) -> np.ndarray:
    """``Q`` (9, 9) over ``dt`` [s]: continuous white jerk on the centre, random walk on shape.

    Args:
        dt: time step [s].
        jerk_noise: spectral density of the jerk [m^2/s^5].
        shape_noise: spectral density of each semi-axis' random walk [m^2/s].
        angle_noise: spectral density of the orientation's random walk [rad^2/s].
    """
    Q = np.zeros((STATE_DIM, STATE_DIM))
    # order_by_dim=False lays the block out as [x, y, vx, vy, ax, ay], the state's order.
    Q[:6, :6] = Q_continuous_white_noise(
        dim=3, dt=dt, spectral_density=jerk_noise, block_size=2, order_by_dim=False
    )
    Q[6, 6] = Q[7, 7] = shape_noise * dt
    Q[8, 8] = angle_noise * dt
    return Q


def measurement_noise(
    ellipses: np.ndarray, center_std: float, shape_std: float, angle_std: float
) -> np.ndarray:
    """Per-measurement ``R`` (m, 5, 5) for measured ellipses ``(m, 5)``.

    The orientation variance grows as the ellipse becomes circular: the major-axis
    direction of a cluster is determined to about ``shape_std / (a - b)`` rad.
    """
    R = np.zeros((ellipses.shape[0], MEASUREMENT_DIM, MEASUREMENT_DIM))
    R[:, _DIAGONAL, _DIAGONAL] = measurement_variances(ellipses, center_std, shape_std, angle_std)
    return R


def measurement_variances(
    ellipses: np.ndarray, center_std: float, shape_std: float, angle_std: float
) -> np.ndarray:
    """The diagonal ``(m, 5)`` of :func:`measurement_noise` (``R`` is diagonal)."""
    variances = np.empty((ellipses.shape[0], MEASUREMENT_DIM))
    variances[:, 0:2] = center_std**2
    variances[:, 2:4] = shape_std**2
    axis_gap = np.maximum(np.abs(ellipses[:, 2] - ellipses[:, 3]), 1e-6)
    variances[:, 4] = angle_std**2 + (shape_std / axis_gap) ** 2
    return variances


def align_measurements(z: np.ndarray, x_pred: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Rewrite measurements ``z (m, 5)`` into the equivalent ellipse closest to ``x_pred``.

    Two candidates per measurement, ``[a, b, theta]`` and ``[b, a, theta + pi/2]``, each
    with its orientation innovation wrapped to ``(-pi/2, pi/2]``; the one with the smaller
    innovation, normalised by ``R`` (m, 5, 5), is returned. Centres are unchanged.
    """
    return align_to_prediction(z, x_pred, R.diagonal(axis1=1, axis2=2))


def align_to_prediction(z: np.ndarray, x_pred: np.ndarray, variances: np.ndarray) -> np.ndarray:
    """:func:`align_measurements` with the diagonal ``(m, 5)`` of ``R``."""
    pred = x_pred[:, MEASURED]
    # Both candidates at once: (2, m, 5), the measurement and its swapped form.
    candidates = np.stack((z, z[:, _SWAPPED]))
    candidates[1, :, 4] += np.pi / 2
    angle = pred[:, 4] + wrap_half_pi(candidates[:, :, 4] - pred[:, 4])
    candidates[:, :, 4] = angle
    shape_cost = ((candidates[:, :, 2:4] - pred[:, 2:4]) ** 2 / variances[:, 2:4]).sum(axis=2)
    costs = shape_cost + (angle - pred[:, 4]) ** 2 / variances[:, 4]
    return np.where((costs[1] < costs[0])[:, None], candidates[1], candidates[0])


def batch_predict(
    x: np.ndarray, P: np.ndarray, F: np.ndarray, Q: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Kalman predict of ``n`` tracks at once: ``x (n, 9)``, ``P (n, 9, 9)``.

    Same equations as ``filterpy.kalman.KalmanFilter.predict`` (no control input).
    """
    return x @ F.T, F @ P @ F.T + Q


def batch_update(
    x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray, H: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Kalman update of ``n`` tracks with measurements ``z (n, d)``, noise ``R (n, d, d)``.

    Same equations as ``filterpy.kalman.KalmanFilter.update`` with the Joseph-form
    covariance ``(I - KH) P (I - KH)' + K R K'``. Without ``H`` the measurement is
    ``[x, y, a, b, theta]`` and products with the 0/1 matrix ``H`` are done by indexing,
    which is exact; otherwise ``H (d, 9)`` (shared by all tracks) is used as given.
    """
    if H is not None:
        return _batch_update_dense(x, P, z, R, H)
    y = z - x[:, MEASURED]
    PHT = P[:, :, MEASURED]
    S = PHT[:, MEASURED, :] + R
    K = PHT @ np.linalg.inv(S)
    x_new = x + (K @ y[:, :, None])[:, :, 0]
    I_KH = np.broadcast_to(_EYE, P.shape).copy()
    I_KH[:, :, MEASURED] -= K
    P_new = I_KH @ P @ I_KH.transpose(0, 2, 1) + K @ R @ K.transpose(0, 2, 1)
    return x_new, P_new


def _batch_update_dense(
    x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray, H: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    y = z - x @ H.T
    PHT = P @ H.T
    S = H @ PHT + R
    K = PHT @ np.linalg.inv(S)
    x_new = x + (K @ y[:, :, None])[:, :, 0]
    I_KH = _EYE - K @ H
    P_new = I_KH @ P @ I_KH.transpose(0, 2, 1) + K @ R @ K.transpose(0, 2, 1)
    return x_new, P_new


def predict_horizon(x: np.ndarray, F: np.ndarray, steps: int) -> np.ndarray:
    """States ``(n, steps, 9)`` for ``k = 1..steps`` predict steps from ``x (n, 9)``."""
    out = np.empty((x.shape[0], steps, STATE_DIM))
    state = x
    for k in range(steps):
        state = state @ F.T
        out[:, k] = state
    return out


def canonical_ellipses(shape: np.ndarray, min_semi_axis: float) -> np.ndarray:
    """Map ``[..., (a, b, theta)]`` to ``a >= b >= min_semi_axis``, theta in (-pi/2, pi/2].

    Args:
        shape: array ``(..., 3)`` of semi-axes [m] and orientation [rad], as in the state.
        min_semi_axis: lower bound of both semi-axes [m].
    """
    a = np.maximum(shape[..., 0], min_semi_axis)
    b = np.maximum(shape[..., 1], min_semi_axis)
    swap = b > a
    theta = wrap_half_pi(shape[..., 2] + np.where(swap, np.pi / 2, 0.0))
    return np.stack((np.maximum(a, b), np.minimum(a, b), theta), axis=-1)
