"""Ellipse tracks: association, static/dynamic classification, lifecycle (steps 3-5).

One :class:`TrackTable` holds every track as parallel arrays (row ``i`` is one track), so
each scan costs a fixed number of numpy calls whatever the number of obstacles. Per scan:

1. dynamic tracks are predicted to the scan time; tracks and detections are associated
   (:func:`~zcbf_gym.perception.association.associate`, gated Kuhn-Munkres);
2. every matched track is registered onto an earlier scan (one batched point-to-line
   ICP, :mod:`.reference_scans`): the velocity of its surface with its information
   matrix, over up to ``motion_span`` scans for the static/dynamic test, over the last
   period for the Kalman filter of a dynamic track;
3. the windowed, information-weighted mean of those velocities votes "moving" or "still"
   (:mod:`.motion`: significance plus a speed floor, with hysteresis) -- the paper's
   step 4, made robust against the ellipse-centre drift of partly seen obstacles, and
   sensitive to motion down to ~0.05 m/s;
4. dynamic tracks (the paper's step 5) run a Kalman filter (:mod:`.track_filter`) on the
   ellipse plus, with ``velocity_registration``, the registered velocity.

New tracks start static, as in the paper. Deviation from the paper: every detected track
reports its measured ellipse, which encloses all its points (the filtered centre lags);
the filter supplies velocity, acceleration, coasting and the prediction.

At most ``max_tracks`` tracks exist and at most ``max_tracks`` detections enter the
association (a bounded worst case, :meth:`TrackTable._candidates`, :meth:`TrackTable._admit`).
With ``backend="numba"`` the cost matrix, the bookkeeping of matched tracks, the motion
vote and the Kalman predict/update are one kernel call each
(:mod:`zcbf_gym.perception.kernels.tracking`, :mod:`zcbf_gym.perception.kernels.kalman`);
``backend="numpy"`` is the reference, with the same ids, classes, ages and misses and
floats within 1e-9 (``tests/perception/kernels/test_tracking.py``). Measured with
``python scripts/benchmark_tracking.py`` (20 obstacles, 360 beams, interleaved, shared
machine): the stage without registration costs about a third of the reference's time.
"""

from __future__ import annotations

from time import perf_counter

import numpy as np

from zcbf_gym.perception import free_space_evidence, kalman
from zcbf_gym.perception.association import associate
from zcbf_gym.perception.config import PerceptionConfig
from zcbf_gym.perception.kernels import kalman as kalman_kernels
from zcbf_gym.perception.kernels import tracking as kernels
from zcbf_gym.perception.motion import MotionEvidence
from zcbf_gym.perception.pose_error import PoseErrorModel
from zcbf_gym.perception.reference_scans import ReferenceScans
from zcbf_gym.perception.surfaces import ScanSurface
from zcbf_gym.perception.track_filter import TrackFilters

__all__ = ["ScanSurface", "TrackTable", "associate"]


class TrackTable:
    """All tracks of one perception pipeline, as parallel arrays.

    Public arrays after :meth:`step` (row order is stable between steps except that dropped
    tracks disappear and new ones are appended): ``ids``, ``ellipses (n, 5)``,
    ``is_dynamic``, ``ages``, ``missed``; :meth:`velocities`, :meth:`accelerations` and
    :meth:`covariances` give the Kalman estimates (zero for static tracks).
    ``time_registration`` and ``time_association`` [s] are the times the last step spent
    registering and associating;
    ``n_tracks_capped`` and ``n_detections_capped`` count the unseen tracks dropped and
    the new detections left without a track by the ``max_tracks`` cap in the last step.

    Args:
        config: the perception parameters.
    """

    def __init__(self, config: PerceptionConfig) -> None:
        self.config = config
        self._compiled = config.backend == "numba"
        self.evidence = MotionEvidence(config)
        self.filters = TrackFilters(config)
        self.references = ReferenceScans(config)
        self.pose_error = PoseErrorModel(config)
        self.reset()

    def reset(self) -> None:
        """Forget every track and restart ids at 0."""
        self._next_id = 0
        self._time: float | None = None
        self.pose_error.reset()
        self.ids = np.zeros(0, dtype=np.int64)
        self.ellipses = np.zeros((0, 5))
        self.is_dynamic = np.zeros(0, dtype=bool)
        self.ages = np.zeros(0, dtype=np.int64)
        self.missed = np.zeros(0, dtype=np.int64)
        self._last_detection = np.zeros((0, 5))
        self.free_streak = np.zeros((0, 2))
        self.evidence.reset()
        self.references.reset()
        self.filters.reset()
        self.n_to_dynamic = 0
        self.n_to_static = 0
        self.n_tracks_capped = 0
        self.n_detections_capped = 0
        self.time_registration = 0.0
        self.time_association = 0.0

    @property
    def num_tracks(self) -> int:
        return int(self.ids.shape[0])

    def velocities(self) -> np.ndarray:
        """``(n, 2)`` estimated centre velocities [m/s]; zero for static tracks."""
        return np.where(self.is_dynamic[:, None], self.filters.x[:, 2:4], 0.0)

    def accelerations(self) -> np.ndarray:
        """``(n, 2)`` estimated centre accelerations [m/s^2]; zero for static tracks."""
        return np.where(self.is_dynamic[:, None], self.filters.x[:, 4:6], 0.0)

    def covariances(self) -> np.ndarray:
        """``(n, 9, 9)`` Kalman covariances; zero for static tracks."""
        return np.where(self.is_dynamic[:, None, None], self.filters.P, 0.0)

    def step(
        self,
        detections: np.ndarray,
        time: float,
        points: np.ndarray,
        labels: np.ndarray,
        origin: np.ndarray | None = None,
        free_space: free_space_evidence.FreeSpaceEvidence | None = None,
    ) -> np.ndarray:
        """Advance all tracks to ``time`` [s] with this scan's ellipses ``(m, 5)``.

        ``time`` must not decrease (the caller validates it). ``points (p, 2)`` (world
        frame, beam order) and their cluster ``labels (p,)`` are the scan the detections
        come from (detection ``j`` is cluster ``j``). ``origin (2,)`` [m], the sensor
        position, ranks new detections when the track cap is reached (:meth:`_admit`).
        ``free_space``: this scan's free-space evidence
        (:meth:`~zcbf_gym.perception.free_space_evidence.FreeSpaceMemory.observe`), if any.

        Returns:
            ``(m,)`` int64: the id of the track each detection now belongs to, -1 for a
            detection the cap left without a track (counted in ``n_detections_capped``).
        """
        c = self.config
        dt = 0.0 if self._time is None else time - self._time
        self._time = time
        dynamic_rows = self.is_dynamic
        any_dynamic = bool(dynamic_rows.any())
        if dt > 0.0 and any_dynamic:
            # Reported ellipses move with the filter's predicted displacement until their
            # next detection (coasting, and the centres the association compares).
            if self._compiled:
                self.filters.predict(dynamic_rows, dt, centers=self.ellipses)
            else:
                self.ellipses[dynamic_rows, :2] += self.filters.predict(dynamic_rows, dt)
        start = perf_counter()
        candidates = self._candidates(detections, origin)
        rows, cols = associate(
            self.ellipses[:, :2], detections[candidates, :2], self.gates(dt), self._compiled
        )
        cols = candidates[cols]
        self.time_association = perf_counter() - start
        matched, jumped, young, dynamic = self._match(rows, cols, detections)
        any_jumped = bool(jumped.any())
        surface = ScanSurface(points, labels, detections.shape[0], time)
        surface.centers, surface.shapes = detections[:, :2], detections[:, 2:4]
        start = perf_counter()
        measurements = self.references.measure(
            rows, young, dynamic, self.filters, cols, matched, surface, jumped
        )
        self.time_registration = perf_counter() - start
        evidence_velocity, information, measured, velocity, covariance, registered = measurements
        # The pose error of a moving sensor (origin is then the pose (3,)).
        information = self.pose_error.apply(
            information,
            matched[:, :2],
            origin,
            dt,
            lambda: self.references.evidence_spans(rows, time),
        )
        turned_static = self._classify(
            (rows, cols, matched),
            jumped,
            (evidence_velocity, information, measured),
            dynamic,
            origin,
            free_space,
        )
        if any_dynamic:
            # Filter updates: the rows dynamic before this scan that stay dynamic (tracks
            # that turned dynamic now started at this detection; the Kalman measurement
            # comes for the rows dynamic before this scan, in row order).
            update = dynamic
            if turned_static is not None:
                update = dynamic & ~turned_static
                stays = ~turned_static[dynamic]
                velocity, covariance, registered = (
                    velocity[stays],
                    covariance[stays],
                    registered[stays],
                )
            if not c.velocity_registration:
                registered = np.zeros(0, dtype=bool)
            self.filters.update(rows[update], matched[update], dt, velocity, covariance, registered)

        if not self._compiled:
            # Every detected track reports its measured ellipse, which encloses all of this
            # scan's points of the obstacle; the filtered centre lags and jitters by a few
            # cm and would leave points outside. The filter supplies velocity and
            # prediction. (The kernel of _match stored them already.)
            self.ellipses[rows] = matched
            self._last_detection[rows] = matched
        if any_jumped:
            self.references.forget(rows[jumped])  # no reference across a re-segmentation
        # A track's first detection is no reference: it is the scan in which it came into
        # view (from behind an occluder, into range), whose edge points are the least
        # reliable (measured on the recorded bag: reappearing wall chunks flipped dynamic).
        # So only the rows matched now (before new tracks are appended) are remembered.
        self.references.remember(rows, cols, surface)
        detection_ids = self._lifecycle(rows, cols, detections, origin, candidates)
        surface.track_ids = detection_ids
        return detection_ids

    def gates(self, dt: float) -> float | np.ndarray:
        """Association gates [m] for a scan ``dt`` [s] after the last one: ``d_max``; for
        dynamic tracks grown at ``association_speed`` for the time beyond ``scan_period``
        (a late or dropped scan). Static tracks keep ``d_max``: they do not move, and a
        wider gate would let wall chunks swap detections (measured on the CARMEN log aces,
        0.5 Hz, at the 10 Hz defaults with pose error terms 0.05/0.05/0.01: one grown gate
        for all raised the dynamic track-frames from 0.05 % to 5.4 %). Even so, at the
        10 Hz defaults on a slow sensor the grown gates of wrongly dynamic wall chunks cost
        a little (aces 2.7 -> 3.5 %, freiburg-079 22.3 -> 23.7 %, ``perception_report.py
        --recordings``): build the config with ``for_scan_period`` (the warning says so)."""
        c = self.config
        extra = c.association_speed * max(dt - c.scan_period, 0.0)
        if extra == 0.0 or not self.is_dynamic.any():
            return c.association_gate
        return np.where(self.is_dynamic, c.association_gate + extra, c.association_gate)

    def _candidates(self, detections: np.ndarray, origin: np.ndarray | None) -> np.ndarray:
        """Indices (ascending) of the detections that may continue or start a track.

        All of them, unless there are more than ``max_tracks``: then only the
        ``max_tracks`` nearest to ``origin`` (the sensor; without it, the first in beam
        order), since no more can hold a track after this scan anyway. This bounds the
        association, the registration and the bookkeeping on scans of clutter (thousands of
        clusters of random returns); the far detections left out are counted in
        ``n_detections_capped``.
        """
        m, cap = detections.shape[0], self.config.max_tracks
        if m <= cap:
            return np.arange(m)
        if origin is None:
            return np.arange(cap)
        distance = np.hypot(detections[:, 0] - origin[0], detections[:, 1] - origin[1])
        return np.sort(np.argsort(distance, kind="stable")[:cap])

    def _match(
        self, rows: np.ndarray, cols: np.ndarray, detections: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Age the tracks, reset the misses of the matched ones; return their detections,
        shape jumps, youth and classes (see :func:`kernels.match_tracks`)."""
        c = self.config
        # Only tracks younger than two motion windows need the fallback registration onto
        # the previous scan (they may have come into view or range just now).
        young_age = 2 * c.motion_window
        if self._compiled:
            matched, flags = kernels.match_tracks(
                self.ellipses,
                self._last_detection,
                self.ages,
                self.missed,
                self.is_dynamic,
                rows,
                cols,
                detections,
                c.shape_jump,
                young_age,
            )
            return matched, flags[0], flags[1], flags[2]
        matched = detections[cols]
        self.ages += 1
        self.missed += 1
        self.missed[rows] = 0
        # A shape jump is a re-segmentation: the motion it suggests is not the obstacle's.
        jumped = np.abs(matched[:, 2:4] - self._last_detection[rows, 2:4]).max(axis=1)
        jumped = jumped > c.shape_jump
        return matched, jumped, self.ages[rows] < young_age, self.is_dynamic[rows]

    def _lifecycle(
        self,
        rows: np.ndarray,
        cols: np.ndarray,
        detections: np.ndarray,
        origin: np.ndarray | None,
        candidates: np.ndarray,
    ) -> np.ndarray:
        """Drop the tracks missed too long, start tracks on the unmatched candidate
        detections (within the cap); return the detections' track ids."""
        m = detections.shape[0]
        detection_ids = np.full(m, -1, dtype=np.int64)
        detection_ids[cols] = self.ids[rows]
        drop = self.missed > self.config.max_missed
        self.n_tracks_capped = 0
        self.n_detections_capped = m - candidates.shape[0]
        new = None
        if candidates.shape[0] > cols.shape[0]:
            unmatched = np.zeros(m, dtype=bool)
            unmatched[candidates] = True
            unmatched[cols] = False
            new = np.flatnonzero(unmatched)
            excess = self.num_tracks - int(np.count_nonzero(drop)) + new.shape[0]
            excess -= self.config.max_tracks
            if excess > 0:
                drop, new = self._admit(excess, drop, new, detections, origin)
            detection_ids[new] = np.arange(self._next_id, self._next_id + new.shape[0])
        if drop.any():
            self._drop(drop)
        if new is not None and new.shape[0]:
            self._add(detections[new])
        return detection_ids

    def _admit(
        self,
        excess: int,
        drop: np.ndarray,
        new: np.ndarray,
        detections: np.ndarray,
        origin: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Make room for ``excess`` tracks over ``max_tracks``: return the rows to drop and
        the detections that start tracks.

        Rule (the worst case stays bounded, and what goes first is what matters least to
        the safety filter): first the tracks not detected in this scan, longest missed
        first and among equal misses the youngest (newest id: the least confirmed); a
        track detected now is never dropped. If that is not room enough, the new
        detections farthest from ``origin`` (the sensor; without it, the last ones in
        beam order) start no track. Both counts go to the diagnostics
        (``n_tracks_capped``, ``n_detections_capped``).
        """
        unseen = np.flatnonzero(~drop & (self.missed > 0))
        # lexsort: the last key is the primary one.
        order = np.lexsort((-self.ids[unseen], -self.missed[unseen]))
        dropped = unseen[order[:excess]]
        drop = drop.copy()
        drop[dropped] = True
        self.n_tracks_capped = int(dropped.shape[0])
        excess -= dropped.shape[0]
        if excess > 0:
            admitted = new.shape[0] - excess
            if origin is None:
                new = new[:admitted]
            else:
                distance = np.hypot(detections[new, 0] - origin[0], detections[new, 1] - origin[1])
                new = np.sort(new[np.argsort(distance, kind="stable")[:admitted]])
            self.n_detections_capped += int(excess)
        return drop, new

    def _classify(
        self,
        matches: tuple[np.ndarray, np.ndarray, np.ndarray],
        jumped: np.ndarray,
        registration: tuple[np.ndarray, np.ndarray, np.ndarray],
        dynamic: np.ndarray,
        origin: np.ndarray | None,
        free_space: free_space_evidence.FreeSpaceEvidence | None,
    ) -> np.ndarray | None:
        """Vote on the matched tracks (:meth:`MotionEvidence.scan`, then
        :func:`~zcbf_gym.perception.free_space_evidence.verdicts` with this scan's
        ``free_space`` evidence) and apply the verdicts: filters of tracks turning
        dynamic start at their detections, those of tracks turning static stop.

        ``matches``: the matched ``(rows, cols, detections)``; ``registration``: their
        ``(velocity, information, measured)``; ``dynamic``: the rows' classes before the
        vote; ``origin``: the sensor pose (or ``None``).

        Returns which of them turned static now (bool), ``None`` if none did.
        """
        rows, cols, matched = matches
        velocity, information, measured = registration
        turned_dynamic, turned_static, mean_velocity = self.evidence.scan(
            rows, jumped, measured, velocity, information, dynamic
        )
        if free_space is not None and self.config.free_space is not None:
            turned_dynamic, turned_static, streak, moved, vetoed = free_space_evidence.verdicts(
                self.config.free_space,
                free_space,
                (self.ids[rows], cols, matched[:, :2], origin),
                self.free_streak[rows],
                self._time,
                (turned_dynamic, turned_static, mean_velocity, dynamic),
            )
            self.free_streak[rows] = streak
            # A track seen moving is no evidence of rest, a vetoed verdict no evidence of
            # motion (both backends share the votes).
            self.evidence.still_votes[rows[moved]] = 0
            self.evidence.moving_votes[rows[vetoed]] = 0
        self.n_to_dynamic = int(np.count_nonzero(turned_dynamic))
        self.n_to_static = int(np.count_nonzero(turned_static))
        if self.n_to_static:
            self.is_dynamic[rows[turned_static]] = False
            self.filters.stop(rows[turned_static])
        if self.n_to_dynamic:
            # Tracks that just turned dynamic start their filter at this detection already.
            started = rows[turned_dynamic]
            self.filters.start(started, matched[turned_dynamic], mean_velocity[turned_dynamic])
            self.is_dynamic[started] = True
        return turned_static if self.n_to_static else None

    def _drop(self, drop: np.ndarray) -> None:
        if not drop.any():
            return
        keep = ~drop
        for name in self._ARRAYS:
            setattr(self, name, getattr(self, name)[keep])
        self.evidence.keep(keep)
        self.filters.keep(keep)
        self.references.keep(keep)

    def _add(self, detections: np.ndarray) -> None:
        k = detections.shape[0]
        if k == 0:
            return
        new = {
            "ids": np.arange(self._next_id, self._next_id + k, dtype=np.int64),
            "ellipses": detections.copy(),
            "is_dynamic": np.zeros(k, dtype=bool),
            "ages": np.zeros(k, dtype=np.int64),
            "missed": np.zeros(k, dtype=np.int64),
            "_last_detection": detections.copy(),
            "free_streak": np.full((k, 2), np.nan),
        }
        self._next_id += k
        for name in self._ARRAYS:
            setattr(self, name, np.concatenate((getattr(self, name), new[name])))
        self.evidence.append(k)
        self.filters.append(k)
        self.references.append(k)

    _ARRAYS = (
        "ids",
        "ellipses",
        "is_dynamic",
        "ages",
        "missed",
        "_last_detection",
        "free_streak",
    )

    def predict(self, steps: int, dt: float) -> np.ndarray:
        """Ellipses ``(n, steps, 5)`` for ``k = 1..steps`` scans of ``dt`` [s] ahead.

        Dynamic tracks move by their Kalman model's predicted displacement (no update,
        state unchanged) and keep their reported shape (the model's shape is constant);
        static tracks stay where they are. (numba backend: one kernel call,
        :func:`~zcbf_gym.perception.kernels.kalman.horizon_ellipses`.)
        """
        if self._compiled:
            F = kalman.transition_matrix(dt)
            return kalman_kernels.horizon_ellipses(
                self.ellipses, self.is_dynamic, self.filters.x, F, steps
            )
        out = np.broadcast_to(self.ellipses[:, None, :], (self.num_tracks, steps, 5)).copy()
        dynamic = self.is_dynamic
        if steps and dynamic.any():
            out[dynamic, :, :2] += self.filters.horizon_displacements(dynamic, steps, dt)
        return out
