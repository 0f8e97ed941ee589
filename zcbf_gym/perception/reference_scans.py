"""Registration references of the tracks and their surface velocities (for step 4).

:class:`ReferenceScans` keeps the last ``motion_span`` scans (:class:`ScanSurface`) and,
per track row and scan, the cluster, ellipse centre and semi-axes the track had there.
:meth:`ReferenceScans.measure` registers every matched track's points onto its
reference scans in one batched point-to-line ICP
(:func:`~zcbf_gym.perception.registration.register_onto_scans`): the evidence of the
static/dynamic test (:mod:`zcbf_gym.perception.motion`) and the Kalman filter's velocity
measurement (:mod:`zcbf_gym.perception.track_filter`).

Backends: ``"numpy"`` (the reference: ``cKDTree`` plus a fixed number of numpy calls per
scan) and ``"numba"`` (:mod:`zcbf_gym.perception.kernels.registration`: one kernel call
for ``measure``, one for ``remember``; the same arithmetic in the same order, so the
outputs agree to rounding -- on the test scenes and the recorded bag they are identical).
Measured (``python scripts/benchmark_registration.py``, 20 obstacles in view, 360 beams,
shared 2-core machine, one run): measure + remember 0.89 ms per scan with numpy, 0.081 ms
with numba (11x; ``np.add`` on 8 floats 0.52 us); on the recorded bag (``--bag``, 512
beams, 400 scans) 1.02 against 0.089 ms. The compiled cost is bounded by the
scan, not by the tracks: at most ``2 iterations x (3 jobs x points) x points`` distance
evaluations however many tracks there are (typically ~8 per point: the grid search), so
no cap on tracks or points is needed (measured with ``--random-points``: 360 beams of
random points, every point a track, ``time_registration`` 0.20 ms with numba, 9.5 ms with
numpy).
"""

from __future__ import annotations

import numpy as np

from zcbf_gym.perception import registration
from zcbf_gym.perception.config import PerceptionConfig
from zcbf_gym.perception.kernels import registration as kernels
from zcbf_gym.perception.kernels import surfaces as surface_kernels
from zcbf_gym.perception.surfaces import ScanSurface
from zcbf_gym.perception.track_filter import TrackFilters


class ReferenceScans:
    """Ring of the last ``motion_span`` scans and every track's history in them.

    Rows follow the :class:`~zcbf_gym.perception.tracking.TrackTable`, which calls
    :meth:`keep` and :meth:`append` whenever its rows change.

    With ``config.backend == "numba"`` the scans are kept as flat arrays (a ring of
    outline tables with a nearest-neighbour grid each, :mod:`zcbf_gym.perception.kernels.
    surfaces`) and :meth:`measure` and :meth:`remember` are one compiled call each;
    ``"numpy"`` keeps the :class:`ScanSurface` objects and runs the numpy reference. Both
    give the same measurements (to rounding).

    Args:
        config: the perception parameters.
    """

    #: Points per ring slot allocated at first (grown to the largest scan seen).
    INITIAL_CAPACITY = 512
    #: Smallest cell [m] of the compiled backend's nearest-neighbour grids.
    cell_size = surface_kernels.CELL_SIZE

    def __init__(self, config: PerceptionConfig) -> None:
        self.config = config
        # Information [1/m^2] of the difference of two independent ellipse centres, the
        # motion test's fallback measurement: 1 / (2 sigma_c^2).
        self._center_information = 1.0 / (2.0 * config.motion_center_std**2)
        self._compiled = config.backend == "numba"
        final_gate = 3.0 * config.registration_std  # as registration.register_onto_tables
        self._params = np.array(
            [
                config.registration_gate,
                final_gate,
                final_gate**2,
                config.registration_std**2,
                self._center_information,
                config.motion_shape_tolerance,
                config.thin_axis_ratio,
            ]
        )
        self.reset()

    def reset(self) -> None:
        """No scans, no tracks."""
        span = self.config.motion_span
        self._slot = 0
        self._surfaces: list[ScanSurface | None] = [None] * span
        # Per ring slot (Python lists: a handful of scalars, cheaper than numpy calls).
        self._times: list[float] = [0.0] * span
        self._kept = [False] * span
        self._slot_times = np.zeros(span)
        self._kept_slots = np.zeros(span, dtype=bool)
        if self._compiled:
            self._allocate_ring(self.INITIAL_CAPACITY)
        self._cluster_history = np.zeros((0, span), dtype=np.int64)
        # Per track row and slot: the detected ellipse's centre and semi-axes [m].
        self._ellipse_history = np.zeros((0, span, 4))

    def forget(self, rows: np.ndarray) -> None:
        """No reference before now for ``rows`` (a re-segmentation)."""
        self._cluster_history[rows] = -1

    def keep(self, keep: np.ndarray) -> None:
        """Keep only the rows ``keep`` (bool mask)."""
        self._cluster_history = self._cluster_history[keep]
        self._ellipse_history = self._ellipse_history[keep]

    def append(self, k: int) -> None:
        """Append ``k`` rows without history."""
        span = self.config.motion_span
        self._cluster_history = np.concatenate(
            (self._cluster_history, np.full((k, span), -1, dtype=np.int64))
        )
        self._ellipse_history = np.concatenate((self._ellipse_history, np.zeros((k, span, 4))))

    def measure(
        self,
        rows: np.ndarray,
        young: np.ndarray,
        dynamic_rows: np.ndarray,
        filters: TrackFilters,
        cols: np.ndarray,
        matched: np.ndarray,
        surface: ScanSurface,
        jumped: np.ndarray,
    ) -> tuple[np.ndarray, ...]:
        """Surface velocities of the matched tracks, from one batched registration.

        Evidence (every track): registered onto the oldest of the last ``motion_span``
        scans in which the track was detected (else the oldest kept): over ``s`` scans a
        slow motion moves the surface ``s`` times farther than in one period while the
        registration error stays that of one registration. Where that has too few
        matched points (an obstacle coming into view or range), the registration onto the
        previous scan is used (for ``young`` rows only), else the shift of the ellipse
        centre since the reference (:meth:`_center_shift_information`) if the track had
        about the same shape there (``motion_shape_tolerance``); after a shape jump there
        is no evidence. Kalman measurement (dynamic tracks): registered onto the previous
        scan, the mean velocity over the last scan period. All onto the whole reference
        scan (:func:`~zcbf_gym.perception.registration.register_onto_tables`).

        Args:
            rows: ``(r,)`` the matched track rows, ``dynamic_rows (r,)`` whether each is
                dynamic, ``filters`` their Kalman filters (for the initial translations).
            cols: ``(r,)`` their detections (clusters of ``surface``), ``matched (r, 5)``
                the detected ellipses, ``jumped (r,)`` whose shape jumped.
            surface: this scan.

        Returns ``(velocity (r, 2) [m/s], information (r, 2, 2) [s^2/m^2], measured (r,))``
        of the evidence (meaningful where ``measured``) and, for the dynamic rows only (in
        row order), ``(velocity (d, 2) [m/s], covariance (d, 2, 2) [m^2/s^2], registered
        (d,))`` of the Kalman measurement (meaningful where ``registered``).
        """
        if self._compiled:
            return self._measure_compiled(
                rows, young, dynamic_rows, filters, cols, matched, surface, jumped
            )
        r = rows.shape[0]
        dynamic = np.flatnonzero(dynamic_rows)
        n_dynamic = dynamic.shape[0]
        previous = self._slot
        span_slots = self.config.motion_span
        # Ring slots from the oldest kept scan to the previous one (earlier than now).
        order = [
            slot
            for slot in ((previous + 1 + i) % span_slots for i in range(span_slots))
            if self._kept[slot] and self._times[slot] < surface.time
        ]
        if r == 0 or not order:
            return (
                np.zeros((r, 2)),
                np.zeros((r, 2, 2)),
                np.zeros(r, dtype=bool),
                np.zeros((n_dynamic, 2)),
                np.zeros((n_dynamic, 2, 2)),
                np.zeros(n_dynamic, dtype=bool),
            )
        if len(order) == 1:
            oldest = np.full(r, order[0])
        else:
            slots = np.array(order)
            detected = self._cluster_history[rows[:, None], slots] >= 0
            oldest = np.where(detected.any(axis=1), slots[detected.argmax(axis=1)], order[0])
        # Jobs: every row onto its oldest scan; young rows whose oldest is not the previous
        # scan also onto the previous one (used where the oldest has too few matched
        # points: an obstacle coming into view or range); dynamic rows onto the previous
        # one (the Kalman measurement).
        second = np.flatnonzero((oldest != previous) & young)
        n_second = second.shape[0]
        n_evidence = r + n_second
        job_row = np.concatenate((np.arange(r), second, dynamic))
        choice = np.concatenate((oldest, np.full(n_second + n_dynamic, previous)))
        job_track = rows[job_row]
        span = surface.time - self._slot_times[choice]
        # Initial translations: the filter's predicted displacement for dynamic tracks,
        # zero for static ones. Not the centre shift: along a wall chunk it is the chunk
        # sliding, ICP keeps the start in the unobservable direction, and noisy normals
        # leak it into the measured one (measured: wall chunks flipped dynamic).
        if n_dynamic:
            displacement = filters.displacement(job_track, span)
            initial = np.where(dynamic_rows[job_row][:, None], displacement, 0.0)
        else:
            initial = np.zeros((job_row.shape[0], 2))
        points, group = _job_points(surface, cols[job_row])
        # The used slots in increasing order and each job's rank among them.
        present = np.zeros(span_slots, dtype=bool)
        present[choice] = True
        used = np.flatnonzero(present)
        reference_index = (np.cumsum(present) - 1)[choice]
        c = self.config
        # Evidence: a few points are enough, their information says how little they pin;
        # the Kalman measurement keeps the stricter minimum (measured: 4 there raised the
        # velocity error on the synthetic scenes from 0.05 to 0.07 m/s).
        min_points = np.full(job_row.shape[0], 4)
        min_points[n_evidence:] = 6
        translation, cov, info, valid = registration.register_onto_tables(
            points,
            group,
            [self._surfaces[slot].reference_table() for slot in used],
            reference_index,
            initial,
            gate=c.registration_gate,
            residual_std=c.registration_std,
            min_points=min_points,
        )
        valid &= ~jumped[job_row]
        # Evidence per row: the oldest reference, else the previous scan's registration.
        if n_second:
            pick = np.arange(r)
            retry = r + np.arange(n_second)
            better = ~valid[second] & valid[retry]
            pick[second[better]] = retry[better]
        else:
            pick = slice(0, r)
        picked, picked_span = valid[pick], span[pick]
        # Fallback: the centre shift since the reference, where the shape is about the same.
        picked_track, picked_slot = job_track[pick], choice[pick]
        past = self._ellipse_history[picked_track, picked_slot]
        shape_change = np.abs(matched[:, 2:4] - past[:, 2:4]).max(axis=1)
        has_center = (self._cluster_history[picked_track, picked_slot] >= 0) & (
            shape_change <= c.motion_shape_tolerance
        )
        center_shift = matched[:, :2] - past[:, :2]
        velocity = np.where(picked[:, None], translation[pick], center_shift)
        velocity /= picked_span[:, None]
        fallback = self._center_shift_information(matched)
        information = np.where(picked[:, None, None], info[pick], fallback)
        information *= (picked_span * picked_span)[:, None, None]
        measured = (picked | has_center) & ~jumped
        evidence_velocity, evidence_information = normal_only_if_thin(
            velocity, information, matched, c.thin_axis_ratio
        )
        kalman = slice(n_evidence, None)
        kalman_span = span[kalman]
        return (
            evidence_velocity,
            evidence_information,
            measured,
            translation[kalman] / kalman_span[:, None],
            cov[kalman] / (kalman_span * kalman_span)[:, None, None],
            valid[kalman],
        )

    def evidence_spans(self, rows: np.ndarray, time: float) -> np.ndarray:
        """Time ``(r,)`` [s] between now and the reference scan that :meth:`measure` (to be
        called first, before :meth:`remember`) registered each of ``rows`` onto for the
        evidence: the oldest kept scan in which the track was detected, else the oldest
        kept (inf without any). The young rows' fallback onto the previous scan is not
        seen here (the span is then over-estimated).

        The same rule as both backends of :meth:`measure`, from the bookkeeping that both
        keep (``_slot_times``, ``_kept_slots``, ``_cluster_history``).
        """
        span_slots = self.config.motion_span
        ring = (self._slot + 1 + np.arange(span_slots)) % span_slots
        usable = ring[self._kept_slots[ring] & (self._slot_times[ring] < time)]
        if usable.shape[0] == 0 or rows.shape[0] == 0:
            return np.full(rows.shape[0], np.inf)
        detected = self._cluster_history[rows[:, None], usable] >= 0
        oldest = np.where(detected.any(axis=1), usable[detected.argmax(axis=1)], usable[0])
        return time - self._slot_times[oldest]

    def remember(self, rows: np.ndarray, cols: np.ndarray, surface: ScanSurface) -> None:
        """Store this scan as the newest registration reference (ring of motion_span):
        track row ``rows[i]`` was detected as cluster ``cols[i]`` of ``surface``."""
        self._slot = slot = (self._slot + 1) % self.config.motion_span
        self._kept_slots[slot] = True
        if self._compiled:
            self._remember_compiled(slot, rows, cols, surface)
            return
        self._surfaces[slot] = surface
        self._kept[slot] = True
        self._times[slot] = surface.time
        self._slot_times[slot] = surface.time
        self._cluster_history[:, slot] = -1
        self._cluster_history[rows, slot] = cols
        self._ellipse_history[rows, slot, :2] = surface.centers[cols]
        self._ellipse_history[rows, slot, 2:] = surface.shapes[cols]

    def _allocate_ring(self, capacity: int) -> None:
        """Ring storage of the compiled backend for scans of up to ``capacity`` points
        (layout: :mod:`zcbf_gym.perception.kernels.surfaces`)."""
        span = self.config.motion_span
        self._ring_points = np.zeros((span, capacity, 6))
        self._ring_count = np.zeros(span, dtype=np.int64)
        self._ring_grid = np.zeros((span, 5))
        self._ring_cell_start = np.zeros((span, surface_kernels.GRID**2 + 1), dtype=np.int64)
        self._ring_cell_points = np.zeros((span, capacity), dtype=np.int64)

    def _remember_compiled(
        self, slot: int, rows: np.ndarray, cols: np.ndarray, surface: ScanSurface
    ) -> None:
        capacity = self._ring_points.shape[1]
        if surface.points.shape[0] > capacity:  # a larger scan than any before: grow once
            old = (self._ring_points, self._ring_count, self._ring_grid, self._ring_cell_start)
            old_cells = self._ring_cell_points
            self._allocate_ring(max(surface.points.shape[0], 2 * capacity))
            self._ring_points[:, :capacity] = old[0]
            self._ring_count[:], self._ring_grid[:], self._ring_cell_start[:] = old[1:]
            self._ring_cell_points[:, :capacity] = old_cells
        self._slot_times[slot] = surface.time
        kernels.store_scan(
            surface.points,
            surface.labels,
            slot,
            self.cell_size,
            self._ring_points,
            self._ring_count,
            self._ring_grid,
            self._ring_cell_start,
            self._ring_cell_points,
            rows,
            cols,
            surface.centers,
            surface.shapes,
            self._cluster_history,
            self._ellipse_history,
        )

    def _measure_compiled(
        self,
        rows: np.ndarray,
        young: np.ndarray,
        dynamic_rows: np.ndarray,
        filters: TrackFilters,
        cols: np.ndarray,
        matched: np.ndarray,
        surface: ScanSurface,
        jumped: np.ndarray,
    ) -> tuple[np.ndarray, ...]:
        """:meth:`measure` in one kernel call. The initial translations of dynamic tracks
        are ``TrackFilters.displacement`` evaluated in the kernel on ``filters.x`` (asking
        the filters for every job's would cost more than the whole registration); the
        backend comparison tests keep the two the same."""
        return kernels.measure_tracks(
            surface.points,
            surface.labels,
            surface.n_clusters,
            rows,
            young,
            dynamic_rows,
            cols,
            matched,
            jumped,
            surface.time,
            self._slot,
            self._slot_times,
            self._kept_slots,
            self._cluster_history,
            self._ellipse_history,
            filters.x,
            self._ring_points,
            self._ring_count,
            self._ring_grid,
            self._ring_cell_start,
            self._ring_cell_points,
            self._params,
        )

    def _center_shift_information(self, ellipses: np.ndarray) -> np.ndarray:
        """Information ``(r, 2, 2)`` [1/m^2] of the shift of two ellipse centres: two
        independent centres across the major axis; along it scaled by ``(b / a)^2``, since
        the centre of a partly seen elongated outline (a wall piece seen through a gap)
        slides along it as the viewpoint moves. (Measured: no information along it for
        ``b < a / 2`` removes the last wall flip on ``paper-static-20`` -- a 3-6 point wall
        piece in a gap -- but delays small far obstacles of the synthetic scenes to
        1.5-2.3 s; telling such pieces by shadowed ends did not work either.)"""
        cos_t, sin_t = np.cos(ellipses[:, 4]), np.sin(ellipses[:, 4])
        along = self._center_information * (ellipses[:, 3] / ellipses[:, 2]) ** 2
        across = np.full(ellipses.shape[0], self._center_information)
        out = np.empty((ellipses.shape[0], 2, 2))
        out[:, 0, 0] = along * cos_t * cos_t + across * sin_t * sin_t
        out[:, 1, 1] = along * sin_t * sin_t + across * cos_t * cos_t
        out[:, 0, 1] = out[:, 1, 0] = (along - across) * cos_t * sin_t
        return out


def normal_only_if_thin(
    velocity: np.ndarray, information: np.ndarray, ellipses: np.ndarray, ratio: float
) -> tuple[np.ndarray, np.ndarray]:
    """``velocity (r, 2)`` and ``information (r, 2, 2)`` with, for thin ellipses
    (``b < ratio * a``), only their components along the minor axis (the outline's
    normal) kept.

    A nearly straight outline (a wall chunk, one face of a box) constrains its normal;
    whatever information it has along its length comes from a few points at its ends or
    at bumps, where chunk re-cuts, shadow edges and mixed returns are (measured on the
    recorded bag: wall chunks flipped dynamic on along-wall "motion"). The velocity is
    projected too: the registration's along-wall estimate is arbitrary, and a degree of
    tilt between the ellipse axis and the fitted normals would leak it into the normal.
    The cost: a thin outline sliding along itself shows no motion, the blind spot the
    registration has for a perfectly flat face anyway.
    """
    thin = ellipses[:, 3] < ratio * ellipses[:, 2]
    if not thin.any():
        return velocity, information
    nx, ny = -np.sin(ellipses[thin, 4]), np.cos(ellipses[thin, 4])
    block = information[thin]
    along_normal = (
        nx * nx * block[:, 0, 0] + 2.0 * nx * ny * block[:, 0, 1] + ny * ny * block[:, 1, 1]
    )
    out = information.copy()
    out[thin, 0, 0] = along_normal * nx * nx
    out[thin, 1, 1] = along_normal * ny * ny
    out[thin, 0, 1] = out[thin, 1, 0] = along_normal * nx * ny
    projected = velocity.copy()
    normal_speed = nx * velocity[thin, 0] + ny * velocity[thin, 1]
    projected[thin, 0], projected[thin, 1] = normal_speed * nx, normal_speed * ny
    return projected, out


def _job_points(surface: ScanSurface, clusters: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The points of cluster ``clusters[j]`` of ``surface`` for every job ``j``, job after
    job (beam order within each), and their job index: one gather whatever the number
    of jobs (the points sorted by label once, each job a run of that order)."""
    by_label, first, counts = surface.label_runs()
    lengths = counts[clusters]
    ends = np.cumsum(lengths)
    index = np.arange(ends[-1]) + np.repeat(first[clusters] - (ends - lengths), lengths)
    return surface.points[by_label[index]], np.repeat(np.arange(clusters.shape[0]), lengths)
