"""Ellipse tracks: association, static/dynamic classification, lifecycle (steps 3-5).

One :class:`TrackTable` holds every track as parallel arrays (row ``i`` is one track), so
each scan costs a fixed number of numpy calls whatever the number of obstacles.

Classification (the paper's step 4, made robust). The paper calls an ellipse static when its
centre moved less than ``d_min`` since the last frame. Frame-to-frame, the centre of a
minimum bounding ellipse jitters by about a centimetre (beams enter and leave the
obstacle's edges) and drifts when the robot moves round a partially seen obstacle, so a
single-frame test flips static obstacles to dynamic all the time. Here a matched track
is judged against the scan ``W`` scans ago (``classification_window``): it shows "moving"
evidence only if (a) its centre moved more than ``d_min`` per scan over that span and (b)
most of its points left the surface it showed then (both directions;
:func:`~zcbf_gym.perception.surfaces.surface_motion`). (b) is what keeps a partially seen
static obstacle static while faces appear and vanish and its centre drifts.
``dynamic_confirm_scans`` consecutive "moving" verdicts turn a track dynamic (its filter
starts with the least-squares velocity of the window),
``static_confirm_scans`` "still" verdicts turn it back, and a jump of the ellipse shape
(occlusion, split, merge) restarts the window. Known blind spot: a flat face sliding
along itself keeps its points on the old surface, so it reads as static.
New tracks start static, as in the paper.

Dynamic tracks (the paper's step 5) get a Kalman filter; besides the ellipse it measures
the velocity by registering the track's points onto the previous scan
(:mod:`zcbf_gym.perception.registration`, ``velocity_registration``). Deviation from the
paper: every detected track reports its measured ellipse, which encloses all its points
(the filtered centre lags); the filter supplies velocity, acceleration, coasting and the
prediction.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from scipy.optimize import linear_sum_assignment

from zcbf_gym.perception import kalman, registration
from zcbf_gym.perception.config import PerceptionConfig
from zcbf_gym.perception.surfaces import ScanSurface, surface_motion

__all__ = ["ScanSurface", "TrackTable", "associate", "surface_motion"]


def associate(
    track_centers: np.ndarray, detection_centers: np.ndarray, gate: float
) -> tuple[np.ndarray, np.ndarray]:
    """Gated Kuhn-Munkres assignment on centre distances.

    Pairs farther apart than ``gate`` are never matched. Distances above the gate are
    replaced by a cost larger than any sum of admissible ones, so the assignment first
    maximises the number of admissible pairs, then minimises their total distance.

    Args:
        track_centers: ``(n, 2)`` predicted track centres [m].
        detection_centers: ``(m, 2)`` detected ellipse centres [m].
        gate: ``d_max`` [m].

    Returns:
        ``(rows, cols)``: track ``rows[i]`` continues as detection ``cols[i]``.
    """
    n, m = track_centers.shape[0], detection_centers.shape[0]
    if n == 0 or m == 0:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty
    distance = np.hypot(
        track_centers[:, None, 0] - detection_centers[None, :, 0],
        track_centers[:, None, 1] - detection_centers[None, :, 1],
    )
    admissible = distance <= gate
    cost = np.where(admissible, distance, gate * (min(n, m) + 1))
    rows, cols = linear_sum_assignment(cost)
    keep = admissible[rows, cols]
    return rows[keep], cols[keep]


def _velocity_from_history(times: np.ndarray, centers: np.ndarray) -> np.ndarray:
    """Least-squares slope [m/s] of ``centers (r, W, 2)`` over ``times (r, W)`` (NaN = gap)."""
    valid = ~np.isnan(times)
    count = np.maximum(valid.sum(axis=1), 1)
    t = np.where(valid, times, 0.0)
    t_mean = t.sum(axis=1) / count
    dt = np.where(valid, times - t_mean[:, None], 0.0)
    c = np.where(valid[:, :, None], centers, 0.0)
    c_mean = c.sum(axis=1) / count[:, None]
    dc = np.where(valid[:, :, None], centers - c_mean[:, None, :], 0.0)
    denominator = (dt * dt).sum(axis=1)
    slope = (dt[:, :, None] * dc).sum(axis=1) / np.maximum(denominator, 1e-12)[:, None]
    return np.where((denominator > 1e-12)[:, None], slope, 0.0)


class TrackTable:
    """All tracks of one perception pipeline, as parallel arrays.

    Public arrays after :meth:`step` (row order is stable between steps except that dropped
    tracks disappear and new ones are appended): ``ids``, ``ellipses (n, 5)``,
    ``is_dynamic``, ``ages``, ``missed``; :meth:`velocities`, :meth:`accelerations` and
    :meth:`covariances` give the Kalman estimates (zero for static tracks).

    Args:
        config: the perception parameters.
    """

    def __init__(self, config: PerceptionConfig) -> None:
        self.config = config
        self._measurement_std = (
            config.center_measurement_std,
            config.shape_measurement_std,
            config.angle_measurement_std,
        )
        self._model_dt: float | None = None
        self._F = self._Q = np.eye(kalman.STATE_DIM)
        self.reset()

    def reset(self) -> None:
        """Forget every track and restart ids at 0."""
        window = self.config.classification_window + 1
        self._next_id = 0
        self._time: float | None = None
        self.ids = np.zeros(0, dtype=np.int64)
        self.ellipses = np.zeros((0, 5))
        self.is_dynamic = np.zeros(0, dtype=bool)
        self.ages = np.zeros(0, dtype=np.int64)
        self.missed = np.zeros(0, dtype=np.int64)
        self._moving_votes = np.zeros(0, dtype=np.int64)
        self._still_votes = np.zeros(0, dtype=np.int64)
        self._last_shape = np.zeros((0, 2))
        self._history_t = np.zeros((0, window))
        self._history_c = np.zeros((0, window, 2))
        self._x = np.zeros((0, kalman.STATE_DIM))
        self._P = np.zeros((0, kalman.STATE_DIM, kalman.STATE_DIM))
        self._surfaces: deque[ScanSurface] = deque(maxlen=self.config.classification_window)
        self.n_to_dynamic = 0
        self.n_to_static = 0

    @property
    def num_tracks(self) -> int:
        return int(self.ids.shape[0])

    def velocities(self) -> np.ndarray:
        """``(n, 2)`` estimated centre velocities [m/s]; zero for static tracks."""
        return np.where(self.is_dynamic[:, None], self._x[:, 2:4], 0.0)

    def accelerations(self) -> np.ndarray:
        """``(n, 2)`` estimated centre accelerations [m/s^2]; zero for static tracks."""
        return np.where(self.is_dynamic[:, None], self._x[:, 4:6], 0.0)

    def covariances(self) -> np.ndarray:
        """``(n, 9, 9)`` Kalman covariances; zero for static tracks."""
        return np.where(self.is_dynamic[:, None, None], self._P, 0.0)

    def _model(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        # Stamps like 0.1 * k differ in the last bits: reuse the matrices for those too.
        if self._model_dt is None or abs(dt - self._model_dt) > 1e-9 * max(dt, 1e-9):
            c = self.config
            self._F = kalman.transition_matrix(dt)
            self._Q = kalman.process_noise(dt, c.jerk_noise, c.shape_noise, c.angle_noise)
            self._model_dt = dt
        return self._F, self._Q

    def step(
        self, detections: np.ndarray, time: float, points: np.ndarray, labels: np.ndarray
    ) -> np.ndarray:
        """Advance all tracks to ``time`` [s] with this scan's ellipses ``(m, 5)``.

        ``time`` must not decrease (the caller validates it). ``points (p, 2)`` (world
        frame, beam order) and their cluster ``labels (p,)`` are the scan the detections
        come from (detection ``j`` is cluster ``j``).

        Returns:
            ``(m,)`` int64: the id of the track each detection now belongs to.
        """
        c = self.config
        dt = 0.0 if self._time is None else time - self._time
        self._time = time
        dynamic = self.is_dynamic
        if dt > 0.0 and dynamic.any():
            F, Q = self._model(dt)
            before = self._x[dynamic, :2]
            self._x[dynamic], self._P[dynamic] = kalman.batch_predict(
                self._x[dynamic], self._P[dynamic], F, Q
            )
            # Reported ellipses move with the filter's predicted displacement until their
            # next detection (coasting, and the centres the association compares).
            self.ellipses[dynamic, :2] += self._x[dynamic, :2] - before
        rows, cols = associate(self.ellipses[:, :2], detections[:, :2], c.association_gate)

        self._record_history(rows, detections[cols], time)
        self.ages += 1
        self.missed += 1
        self.missed[rows] = 0
        matched = detections[cols]
        previous = self._surfaces[-1] if self._surfaces else None
        surface = ScanSurface(points, labels, detections.shape[0])
        off_surface = self._off_surface(surface, rows, cols)
        self._surfaces.append(surface)
        turned_dynamic = self._classify(rows, matched, off_surface)
        # Tracks that just turned dynamic start their filter at this detection already.
        self._start_kalman(rows[turned_dynamic], matched[turned_dynamic])

        # Every detected track reports its measured ellipse, which encloses all of this
        # scan's points of the obstacle; the filtered centre lags and jitters by a few cm
        # and would leave points outside. The filter supplies velocity and prediction.
        self.ellipses[rows] = matched
        update = self.is_dynamic[rows] & ~turned_dynamic
        self._update_kalman(rows[update], matched[update], cols[update], dt, previous, surface)

        detection_ids = np.empty(detections.shape[0], dtype=np.int64)
        detection_ids[cols] = self.ids[rows]
        unmatched = np.ones(detections.shape[0], dtype=bool)
        unmatched[cols] = False
        detection_ids[unmatched] = np.arange(self._next_id, self._next_id + unmatched.sum())
        self._drop(self.missed > self.config.max_missed)
        self._add(detections[unmatched], time)
        surface.track_ids = detection_ids
        return detection_ids

    def _off_surface(self, surface: ScanSurface, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Surface motion of the matched tracks since ``W`` scans ago, ``(len(rows),)``.

        Both directions are measured and the smaller share is used: this scan's points off
        the old surface, and the old points off this scan's surface. A static obstacle
        whose visible part grows (it comes into range, an occluder leaves) has new points
        off the old surface but keeps its old points on the new one, and vice versa when
        the visible part shrinks; a moving obstacle is off in both directions.
        """
        if len(self._surfaces) < self.config.classification_window:
            return np.ones(rows.shape[0])
        old = self._surfaces[0]
        tolerance = self.config.surface_tolerance
        forward = surface_motion(surface.points, surface.labels, surface.n_clusters, old, tolerance)
        backward_old = surface_motion(old.points, old.labels, old.n_clusters, surface, tolerance)
        backward = np.ones(rows.shape[0])
        old_cluster = old.cluster_of_tracks(self.ids[rows])
        found = old_cluster >= 0
        backward[found] = backward_old[old_cluster[found]]
        return np.minimum(forward[cols], backward)

    def _record_history(self, rows: np.ndarray, matched: np.ndarray, time: float) -> None:
        self._history_t[:, :-1] = self._history_t[:, 1:]
        self._history_c[:, :-1] = self._history_c[:, 1:]
        self._history_t[:, -1] = np.nan
        self._history_c[:, -1] = np.nan
        self._history_t[rows, -1] = time
        self._history_c[rows, -1] = matched[:, :2]
        # A shape jump is a re-segmentation: the centre jump it causes is not motion.
        jumped = rows[
            np.abs(matched[:, 2:4] - self._last_shape[rows]).max(axis=1) > self.config.shape_jump
        ]
        self._history_t[jumped, :-1] = np.nan
        self._history_c[jumped, :-1] = np.nan
        self._last_shape[rows] = matched[:, 2:4]

    def _classify(
        self, rows: np.ndarray, matched: np.ndarray, off_surface: np.ndarray
    ) -> np.ndarray:
        """Vote on the matched tracks; return which of them turn dynamic now (bool).

        A track is judged only when it was also detected ``W`` scans ago (else its votes
        are held): "moving" needs both its centre to have moved more than ``d_min`` per
        scan and most of its points to have left that scan's surface.
        """
        c = self.config
        old_t = self._history_t[rows, 0]
        decided = ~np.isnan(old_t)
        span = (self._history_t[rows, -1] - old_t) / c.scan_period
        displacement = np.hypot(*(matched[:, :2] - self._history_c[rows, 0]).T)
        moving = (displacement > c.static_displacement * span) & (
            off_surface > c.surface_moved_fraction
        )
        moving_votes, still_votes = self._moving_votes[rows], self._still_votes[rows]
        self._moving_votes[rows] = np.where(
            decided, np.where(moving, moving_votes + 1, 0), moving_votes
        )
        self._still_votes[rows] = np.where(
            decided, np.where(moving, 0, still_votes + 1), still_votes
        )

        dynamic = self.is_dynamic[rows]
        turned_dynamic = ~dynamic & (self._moving_votes[rows] >= c.dynamic_confirm_scans)
        turned_static = dynamic & (self._still_votes[rows] >= c.static_confirm_scans)
        self.n_to_dynamic = int(turned_dynamic.sum())
        self.n_to_static = int(turned_static.sum())
        self.is_dynamic[rows[turned_static]] = False
        self._P[rows[turned_static]] = 0.0
        return turned_dynamic

    def _start_kalman(self, rows: np.ndarray, matched: np.ndarray) -> None:
        """Start the filters of tracks turning dynamic at their detection ``matched``."""
        if rows.shape[0] == 0:
            return
        c = self.config
        x = np.zeros((rows.shape[0], kalman.STATE_DIM))
        x[:, kalman.MEASURED] = matched
        x[:, 2:4] = _velocity_from_history(self._history_t[rows], self._history_c[rows])
        std = np.array(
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
        self._x[rows] = x
        self._P[rows] = np.diag(std**2)
        self.is_dynamic[rows] = True

    def _update_kalman(
        self,
        rows: np.ndarray,
        matched: np.ndarray,
        cols: np.ndarray,
        dt: float,
        previous: ScanSurface | None,
        surface: ScanSurface,
    ) -> None:
        """Kalman update with the ellipses and, where registered, the surface velocity."""
        if rows.shape[0] == 0:
            return
        R = kalman.measurement_noise(matched, *self._measurement_std)
        z = kalman.align_measurements(matched, self._x[rows], R)
        registered = np.zeros(rows.shape[0], dtype=bool)
        if self.config.velocity_registration and previous is not None and dt > 0.0:
            velocity, velocity_cov, registered = self._registered_velocities(
                rows, cols, dt, previous, surface
            )
        plain = rows[~registered]
        self._x[plain], self._P[plain] = kalman.batch_update(
            self._x[plain], self._P[plain], z[~registered], R[~registered]
        )
        if registered.any():
            k = int(registered.sum())
            z7 = np.concatenate((z[registered], velocity[registered]), axis=1)
            R7 = np.zeros((k, kalman.VELOCITY_MEASUREMENT_DIM, kalman.VELOCITY_MEASUREMENT_DIM))
            R7[:, :5, :5] = R[registered]
            R7[:, 5:, 5:] = velocity_cov[registered]
            fit = rows[registered]
            self._x[fit], self._P[fit] = kalman.batch_update(
                self._x[fit], self._P[fit], z7, R7, kalman.measurement_matrix(dt)
            )
        # theta is pi-periodic: keep the state's copy near (-pi/2, pi/2] (P is unaffected).
        self._x[rows, 8] = kalman.wrap_half_pi(self._x[rows, 8])

    def _registered_velocities(
        self,
        rows: np.ndarray,
        cols: np.ndarray,
        dt: float,
        previous: ScanSurface,
        surface: ScanSurface,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Mean velocity over ``dt`` of tracks ``rows`` (detections ``cols``) from registering
        their points onto the previous scan: ``(velocity (k, 2), covariance (k, 2, 2),
        valid (k,))``."""
        k = rows.shape[0]
        previous_cluster = previous.cluster_of_tracks(self.ids[rows])
        group_of_detection = np.full(surface.n_clusters, -1, dtype=np.int64)
        group_of_detection[cols] = np.arange(k)
        group_of_previous = np.full(previous.n_clusters + 1, -1, dtype=np.int64)
        seen = previous_cluster >= 0
        group_of_previous[previous_cluster[seen]] = np.flatnonzero(seen)
        # Noise points (label -1) index the extra last entry, which stays -1.
        current_group = np.where(surface.labels >= 0, group_of_detection[surface.labels], -1)
        previous_group = group_of_previous[previous.labels]
        in_current, in_previous = current_group >= 0, previous_group >= 0
        normals, ends, chords = previous.outline()
        state = self._x[rows]
        initial = (state[:, 2:4] - 0.5 * dt * state[:, 4:6]) * dt
        c = self.config
        translation, information, normal_noise, valid = registration.register_translations(
            surface.points[in_current],
            current_group[in_current],
            previous.points[in_previous],
            previous_group[in_previous],
            normals[in_previous],
            ends[in_previous],
            chords[in_previous],
            initial,
            gate=c.registration_gate,
        )
        covariance = registration.translation_covariance(
            information, normal_noise, c.registration_std
        )
        return translation / dt, covariance / dt**2, valid & seen

    def _drop(self, drop: np.ndarray) -> None:
        if not drop.any():
            return
        keep = ~drop
        for name in self._ARRAYS:
            setattr(self, name, getattr(self, name)[keep])

    def _add(self, detections: np.ndarray, time: float) -> None:
        k = detections.shape[0]
        if k == 0:
            return
        window = self.config.classification_window + 1
        history_t = np.full((k, window), np.nan)
        history_t[:, -1] = time
        history_c = np.full((k, window, 2), np.nan)
        history_c[:, -1] = detections[:, :2]
        new = {
            "ids": np.arange(self._next_id, self._next_id + k, dtype=np.int64),
            "ellipses": detections.copy(),
            "is_dynamic": np.zeros(k, dtype=bool),
            "ages": np.zeros(k, dtype=np.int64),
            "missed": np.zeros(k, dtype=np.int64),
            "_moving_votes": np.zeros(k, dtype=np.int64),
            "_still_votes": np.zeros(k, dtype=np.int64),
            "_last_shape": detections[:, 2:4].copy(),
            "_history_t": history_t,
            "_history_c": history_c,
            "_x": np.zeros((k, kalman.STATE_DIM)),
            "_P": np.zeros((k, kalman.STATE_DIM, kalman.STATE_DIM)),
        }
        self._next_id += k
        for name in self._ARRAYS:
            setattr(self, name, np.concatenate((getattr(self, name), new[name])))

    _ARRAYS = (
        "ids",
        "ellipses",
        "is_dynamic",
        "ages",
        "missed",
        "_moving_votes",
        "_still_votes",
        "_last_shape",
        "_history_t",
        "_history_c",
        "_x",
        "_P",
    )

    def predict(self, steps: int, dt: float) -> np.ndarray:
        """Ellipses ``(n, steps, 5)`` for ``k = 1..steps`` scans of ``dt`` [s] ahead.

        Dynamic tracks move by their Kalman model's predicted displacement (no update,
        state unchanged) and keep their reported shape (the model's shape is constant);
        static tracks stay where they are.
        """
        out = np.broadcast_to(self.ellipses[:, None, :], (self.num_tracks, steps, 5)).copy()
        dynamic = self.is_dynamic
        if steps and dynamic.any():
            x = self._x[dynamic]
            states = kalman.predict_horizon(x, kalman.transition_matrix(dt), steps)
            out[dynamic, :, :2] += states[:, :, :2] - x[:, None, :2]
        return out
