"""Kalman filters of the dynamic tracks, all in one batch (step 5 of Algorithm 1).

:class:`TrackFilters` holds the state ``x (n, 9)`` and covariance ``P (n, 9, 9)`` of every
track row of a :class:`~zcbf_gym.perception.tracking.TrackTable` (meaningful for the
dynamic ones only) and runs :mod:`zcbf_gym.perception.kalman` on them: the ellipse
measurement ``[x, y, a, b, theta]`` and, where the track's points were registered onto
the previous scan, the mean surface velocity over the last scan period.
"""

from __future__ import annotations

import numpy as np

from zcbf_gym.perception import kalman
from zcbf_gym.perception.config import PerceptionConfig
from zcbf_gym.perception.kernels import kalman as kernels

_DIAGONAL5 = np.arange(kalman.MEASUREMENT_DIM)


class TrackFilters:
    """Batched constant-acceleration Kalman filters, one row per track.

    Args:
        config: the perception parameters (noise densities and standard deviations).
    """

    def __init__(self, config: PerceptionConfig) -> None:
        self.config = config
        c = config
        self._measurement_std = (
            c.center_measurement_std,
            c.shape_measurement_std,
            c.angle_measurement_std,
        )
        self._initial_variance = np.diag(
            np.array(
                [
                    c.center_measurement_std,
                    c.center_measurement_std,
                    c.initial_velocity_std,
                    c.initial_velocity_std,
                    c.initial_acceleration_std,
                    c.initial_acceleration_std,
                    c.shape_measurement_std,
                    c.shape_measurement_std,
                    c.angle_measurement_std,
                ]
            )
            ** 2
        )
        self._compiled = config.backend == "numba"
        self.reset()

    def reset(self) -> None:
        """No tracks, and no cached model: a reset table equals a new one bit for bit (the
        model of a dt within 1e-9 of the cached one is reused, so a cache kept across
        episodes would hand the next episode the last one's round-off)."""
        self.x = np.zeros((0, kalman.STATE_DIM))
        self.P = np.zeros((0, kalman.STATE_DIM, kalman.STATE_DIM))
        self._model_dt: float | None = None
        self._F = self._Q = self._H7 = np.eye(kalman.STATE_DIM)

    def _model(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # Stamps like 0.1 * k differ in the last bits: reuse the matrices for those too.
        if self._model_dt is None or abs(dt - self._model_dt) > 1e-9 * max(dt, 1e-9):
            c = self.config
            self._F = kalman.transition_matrix(dt)
            self._Q = kalman.process_noise(dt, c.jerk_noise, c.shape_noise, c.angle_noise)
            self._H7 = kalman.measurement_matrix(dt)
            self._model_dt = dt
        return self._F, self._Q, self._H7

    def predict(self, rows: np.ndarray, dt: float, centers: np.ndarray | None = None) -> np.ndarray:
        """Predict ``rows`` (mask or indices) by ``dt`` [s]; return their centre shifts.

        With the numba backend, ``centers`` (an ``(n, >= 2)`` array of all rows, e.g. the
        track ellipses) are moved by the shifts in the same kernel call.
        """
        F, Q, _ = self._model(dt)
        if self._compiled:
            if rows.dtype == bool:
                rows = np.flatnonzero(rows)
            if centers is None:
                centers = np.zeros((0, 2))
            return kernels.predict_rows(self.x, self.P, rows, F, Q, centers)
        x = self.x[rows]
        predicted, self.P[rows] = kalman.batch_predict(x, self.P[rows], F, Q)
        self.x[rows] = predicted
        return predicted[:, :2] - x[:, :2]

    def displacement(self, rows: np.ndarray, dt: np.ndarray | float) -> np.ndarray:
        """Centre displacement ``(r, 2)`` [m] over the last ``dt`` [s] (scalar or ``(r,)``)
        of the predicted states of ``rows``: ``(v - a dt / 2) dt``."""
        state = self.x[rows]
        dt = np.reshape(dt, (-1, 1))
        return (state[:, 2:4] - 0.5 * dt * state[:, 4:6]) * dt

    def start(self, rows: np.ndarray, matched: np.ndarray, velocity: np.ndarray) -> None:
        """Start the filters of ``rows`` at their detections ``matched (r, 5)`` with the
        velocities ``(r, 2)`` [m/s] the motion test measured (the acceleration starts at
        zero)."""
        if rows.shape[0] == 0:
            return
        x = np.zeros((rows.shape[0], kalman.STATE_DIM))
        x[:, kalman.MEASURED] = matched
        x[:, 2:4] = velocity
        self.x[rows] = x
        self.P[rows] = self._initial_variance

    def stop(self, rows: np.ndarray) -> None:
        """Forget the covariance of ``rows`` (they turned static)."""
        self.P[rows] = 0.0

    def update(
        self,
        rows: np.ndarray,
        matched: np.ndarray,
        dt: float,
        velocity: np.ndarray,
        velocity_covariance: np.ndarray,
        use_velocity: np.ndarray,
    ) -> None:
        """Kalman update of ``rows`` with their ellipses ``(r, 5)`` and, where
        ``use_velocity (r,)`` (empty: nowhere; nowhere either if ``dt`` [s] is not > 0),
        the registered velocities ``(r, 2)`` [m/s] with covariance ``(r, 2, 2)``."""
        if rows.shape[0] == 0:
            return
        if self._compiled:
            # The velocity rows' model only when used: building it for dt = 0 would change
            # the cached model that the next predict reuses (as the reference does).
            H7 = self._H7
            if use_velocity.shape[0] == 0 or not dt > 0.0:
                use_velocity = np.zeros(rows.shape[0], dtype=bool)
                velocity = np.zeros((rows.shape[0], 2))
                velocity_covariance = np.zeros((rows.shape[0], 2, 2))
            elif use_velocity.any():
                H7 = self._model(dt)[2]
            kernels.update_rows(
                self.x,
                self.P,
                rows,
                matched,
                velocity,
                velocity_covariance,
                use_velocity,
                H7,
                *self._measurement_std,
            )
            return
        x, P = self.x[rows], self.P[rows]
        variances = kalman.measurement_variances(matched, *self._measurement_std)
        z = kalman.align_to_prediction(matched, x, variances)
        n_velocity = int(np.count_nonzero(use_velocity)) if dt > 0.0 else 0
        if n_velocity == rows.shape[0]:
            x, P = self._update_with_velocity(x, P, z, variances, velocity, velocity_covariance, dt)
        elif n_velocity == 0:
            R = np.zeros((rows.shape[0], kalman.MEASUREMENT_DIM, kalman.MEASUREMENT_DIM))
            R[:, _DIAGONAL5, _DIAGONAL5] = variances
            x, P = kalman.batch_update(x, P, z, R)
        else:
            plain = ~use_velocity
            R = np.zeros((rows.shape[0], kalman.MEASUREMENT_DIM, kalman.MEASUREMENT_DIM))
            R[:, _DIAGONAL5, _DIAGONAL5] = variances
            x[plain], P[plain] = kalman.batch_update(x[plain], P[plain], z[plain], R[plain])
            fit = use_velocity
            x[fit], P[fit] = self._update_with_velocity(
                x[fit],
                P[fit],
                z[fit],
                variances[fit],
                velocity[fit],
                velocity_covariance[fit],
                dt,
            )
        # theta is pi-periodic: keep the state's copy near (-pi/2, pi/2] (P is unaffected).
        x[:, 8] = kalman.wrap_half_pi(x[:, 8])
        self.x[rows], self.P[rows] = x, P

    def _update_with_velocity(
        self,
        x: np.ndarray,
        P: np.ndarray,
        z: np.ndarray,
        variances: np.ndarray,
        velocity: np.ndarray,
        velocity_covariance: np.ndarray,
        dt: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        k = x.shape[0]
        dim = kalman.VELOCITY_MEASUREMENT_DIM
        z7 = np.concatenate((z, velocity), axis=1)
        R7 = np.zeros((k, dim, dim))
        R7[:, _DIAGONAL5, _DIAGONAL5] = variances
        R7[:, 5:, 5:] = velocity_covariance
        return kalman.batch_update(x, P, z7, R7, self._model(dt)[2])

    def horizon_displacements(self, rows: np.ndarray, steps: int, dt: float) -> np.ndarray:
        """Centre displacements ``(r, steps, 2)`` [m] of ``rows`` after ``1..steps``
        predict steps of ``dt`` [s] (the state is not changed)."""
        x = self.x[rows]
        states = kalman.predict_horizon(x, kalman.transition_matrix(dt), steps)
        return states[:, :, :2] - x[:, None, :2]

    def keep(self, keep: np.ndarray) -> None:
        """Keep only the rows ``keep`` (bool mask)."""
        self.x, self.P = self.x[keep], self.P[keep]

    def append(self, k: int) -> None:
        """Append ``k`` rows (not filtering yet)."""
        self.x = np.concatenate((self.x, np.zeros((k, kalman.STATE_DIM))))
        self.P = np.concatenate((self.P, np.zeros((k, kalman.STATE_DIM, kalman.STATE_DIM))))
