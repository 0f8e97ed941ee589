"""Registration references of the tracks and their surface velocities (for step 4).

:class:`ReferenceScans` keeps the last ``motion_span`` scans (:class:`ScanSurface`) and,
per track row and scan, the cluster, ellipse centre and semi-axes the track had there.
:meth:`ReferenceScans.measure` registers every matched track's points onto its
reference scans in one batched point-to-line ICP
(:func:`~zcbf_gym.perception.registration.register_onto_scans`): the evidence of the
static/dynamic test (:mod:`zcbf_gym.perception.motion`) and the Kalman filter's velocity
measurement (:mod:`zcbf_gym.perception.track_filter`).
"""

from __future__ import annotations

import numpy as np

from zcbf_gym.perception import registration
from zcbf_gym.perception.config import PerceptionConfig
from zcbf_gym.perception.surfaces import ScanSurface
from zcbf_gym.perception.track_filter import TrackFilters


class ReferenceScans:
    """Ring of the last ``motion_span`` scans and every track's history in them.

    Rows follow the :class:`~zcbf_gym.perception.tracking.TrackTable`, which calls
    :meth:`keep` and :meth:`append` whenever its rows change.

    Args:
        config: the perception parameters.
    """

    def __init__(self, config: PerceptionConfig) -> None:
        self.config = config
        # Information [1/m^2] of the difference of two independent ellipse centres, the
        # motion test's fallback measurement: 1 / (2 sigma_c^2).
        self._center_information = 1.0 / (2.0 * config.motion_center_std**2)
        self.reset()

    def reset(self) -> None:
        """No scans, no tracks."""
        span = self.config.motion_span
        self._slot = 0
        self._surfaces: list[ScanSurface | None] = [None] * span
        self._slot_times = np.zeros(span)
        self._kept = np.zeros(span, dtype=bool)
        self._cluster_history = np.zeros((0, span), dtype=np.int64)
        self._center_history = np.zeros((0, span, 2))
        self._shape_history = np.zeros((0, span, 2))

    def forget(self, rows: np.ndarray) -> None:
        """No reference before now for ``rows`` (a re-segmentation)."""
        self._cluster_history[rows] = -1

    def keep(self, keep: np.ndarray) -> None:
        """Keep only the rows ``keep`` (bool mask)."""
        for name in self._ARRAYS:
            setattr(self, name, getattr(self, name)[keep])

    def append(self, k: int) -> None:
        """Append ``k`` rows without history."""
        span = self.config.motion_span
        new = {
            "_cluster_history": np.full((k, span), -1, dtype=np.int64),
            "_center_history": np.zeros((k, span, 2)),
            "_shape_history": np.zeros((k, span, 2)),
        }
        for name in self._ARRAYS:
            setattr(self, name, np.concatenate((getattr(self, name), new[name])))

    _ARRAYS = ("_cluster_history", "_center_history", "_shape_history")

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
        previous scan is used, else the shift of the ellipse centre since the reference
        (:meth:`_center_shift_information`) if the track had about the same shape there
        (``motion_shape_tolerance``); after a shape jump there is no evidence. Kalman
        measurement (dynamic tracks): registered onto the previous scan, the mean
        velocity over the last scan period. All onto the whole reference scan
        (:func:`~zcbf_gym.perception.registration.register_onto_scans`).

        Args:
            rows: ``(r,)`` the matched track rows, ``dynamic_rows (r,)`` whether each is
                dynamic, ``filters`` their Kalman filters (for the initial translations).
            cols: ``(r,)`` their detections (clusters of ``surface``), ``matched (r, 5)``
                the detected ellipses, ``jumped (r,)`` whose shape jumped.
            surface: this scan.

        Returns ``(velocity (r, 2) [m/s], information (r, 2, 2) [s^2/m^2], measured (r,))``
        of the evidence and ``(velocity (r, 2) [m/s], covariance (r, 2, 2) [m^2/s^2],
        registered (r,))`` of the Kalman measurement (meaningful where ``registered``).
        """
        r = rows.shape[0]
        evidence_velocity = np.zeros((r, 2))
        evidence_information = np.zeros((r, 2, 2))
        measured = np.zeros(r, dtype=bool)
        kalman_velocity = np.zeros((r, 2))
        kalman_covariance = np.zeros((r, 2, 2))
        registered = np.zeros(r, dtype=bool)
        empty = (evidence_velocity, evidence_information, measured)
        empty += (kalman_velocity, kalman_covariance, registered)
        previous = self._slot
        slots = self.config.motion_span
        # Ring slots from the oldest kept scan to the previous one (earlier than now).
        order = (previous + 1 + np.arange(slots)) % slots
        order = order[(self._slot_times[order] < surface.time) & self._kept[order]]
        if r == 0 or order.shape[0] == 0:
            return empty
        dynamic = np.flatnonzero(dynamic_rows)
        detected = self._cluster_history[rows][:, order] >= 0
        oldest = np.where(detected.any(axis=1), order[detected.argmax(axis=1)], order[0])
        # Jobs: every row onto its oldest scan; rows whose oldest is not the previous scan
        # also onto the previous one (used where the oldest has too few matched points:
        # an obstacle coming into view or range); dynamic rows onto the previous one (the
        # Kalman measurement).
        second = np.flatnonzero((oldest != previous) & young)
        job_row = np.concatenate((np.arange(r), second, dynamic))
        n_second = second.shape[0]
        choice = np.concatenate((oldest, np.full(n_second + dynamic.shape[0], previous)))
        span = surface.time - self._slot_times[choice]
        cluster = self._cluster_history[rows[job_row], choice]
        center_shift = matched[job_row, :2] - self._center_history[rows[job_row], choice]
        shape_change = np.abs(
            matched[job_row, 2:4] - self._shape_history[rows[job_row], choice]
        ).max(axis=1)
        has_center = (cluster >= 0) & (shape_change <= self.config.motion_shape_tolerance)
        center_shift = np.where(has_center[:, None], center_shift, 0.0)
        # Initial translations: the filter's predicted displacement for dynamic tracks,
        # zero for static ones. Not the centre shift: along a wall chunk it is the chunk
        # sliding, ICP keeps the start in the unobservable direction, and noisy normals
        # leak it into the measured one (measured: wall chunks flipped dynamic).
        dynamic_job = dynamic_rows[job_row]
        initial = np.where(dynamic_job[:, None], filters.displacement(rows[job_row], span), 0.0)
        # Current points: each matched cluster once per job of its row.
        group_parts = []
        point_parts = []
        for start, job_rows in ((0, np.arange(r)), (r, second), (r + n_second, dynamic)):
            of_detection = np.full(surface.n_clusters + 1, -1, dtype=np.int64)
            of_detection[cols[job_rows]] = start + np.arange(job_rows.shape[0])
            # Noise points (label -1) index the extra last entry, which stays -1.
            job_group = of_detection[surface.labels]
            keep = job_group >= 0 if start else slice(None)
            group_parts.append(job_group[keep])
            point_parts.append(surface.points[keep])
        points = np.concatenate(point_parts)
        group = np.concatenate(group_parts)
        # The used slots in increasing order and each job's rank among them (np.unique
        # with return_inverse, cheaper on a few small integers).
        present = np.zeros(slots, dtype=bool)
        present[choice] = True
        used = np.flatnonzero(present)
        reference_index = (np.cumsum(present) - 1)[choice]
        tables = [self._surfaces[slot].reference_table() for slot in used]
        c = self.config
        translation, cov, info, valid = registration.register_onto_tables(
            points,
            group,
            tables,
            reference_index,
            initial,
            gate=c.registration_gate,
            residual_std=c.registration_std,
            # Evidence: a few points are enough, their information says how little they
            # pin; the Kalman measurement keeps the stricter minimum (measured: 4 there
            # raised the velocity error on the synthetic scenes from 0.05 to 0.07 m/s).
            min_points=np.where(np.arange(job_row.shape[0]) < r + n_second, 4, 6),
        )
        valid &= ~jumped[job_row]
        span2 = (span * span)[:, None, None]
        velocity = np.where(valid[:, None], translation, center_shift) / span[:, None]
        fallback = self._center_shift_information(matched[job_row])
        information = np.where(valid[:, None, None], info, fallback) * span2
        usable = valid | has_center
        # Evidence per row: the oldest reference, else the previous scan's registration.
        pick = np.arange(r)
        retry = r + np.arange(n_second)
        better = ~valid[second] & valid[retry]
        pick[second[better]] = retry[better]
        measured = usable[pick] & ~jumped
        evidence_velocity = velocity[pick]
        evidence_velocity, evidence_information = normal_only_if_thin(
            evidence_velocity, information[pick], matched, c.thin_axis_ratio
        )
        evidence_information[~measured] = 0.0
        kalman = slice(r + n_second, None)
        kalman_velocity[dynamic] = translation[kalman] / span[kalman, None]
        kalman_covariance[dynamic] = cov[kalman] / span2[kalman]
        registered[dynamic] = valid[kalman]
        return (
            evidence_velocity,
            evidence_information,
            measured,
            kalman_velocity,
            kalman_covariance,
            registered,
        )

    def remember(self, rows: np.ndarray, cols: np.ndarray, surface: ScanSurface) -> None:
        """Store this scan as the newest registration reference (ring of motion_span)."""
        self._slot = (self._slot + 1) % self.config.motion_span
        slot = self._slot
        self._surfaces[slot] = surface
        self._kept[slot] = True
        self._slot_times[slot] = surface.time
        self._cluster_history[:, slot] = -1
        self._cluster_history[rows, slot] = cols
        self._center_history[rows, slot] = surface.centers[cols]
        self._shape_history[rows, slot] = surface.shapes[cols]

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
