"""Free-space evidence of the tracks, and what it does to their classes.

:class:`FreeSpaceMemory` keeps the scans of the last ``max_lag`` seconds; each new scan
is tested (:mod:`zcbf_gym.perception.free_space`) against two of them: the newest at
least ``lag`` old, whose evidence turns tracks dynamic, and the newest at least
``veto_lag`` old, in which slow motion shows (asked for only when a veto needs it).
Per track, the points of its cluster that intrude into the reference's free space and
its own points in the reference that this scan sees through count as moved
(:class:`FreeSpaceCounts`).

:func:`verdicts` combines that with the registration's verdicts
(:mod:`zcbf_gym.perception.motion`):

- a static track turns dynamic once its evidence has lasted the reference's age: a
  static object that comes into sight where the reference saw through (a door closing,
  a thin table leg that the reference's beams missed) shows as evidence only until the
  reference is newer than it, a mover keeps showing it (measured on the CARMEN log
  freiburg-079, 2,000 scans: turning dynamic after two scans of evidence left 2.3 % of
  the track-frames dynamic, waiting for the reference's age 0.9 %);
- a registration verdict "moving" is cancelled (the veto) when the track shows no
  evidence against either reference though its registered speed would have moved it
  ``veto_factor`` margins in the older one's age, and the track was seen in that
  reference (or is a chunk of a longer surface, whose rest would have shown it): the
  registration of a wall chunk whose cut ends slide with the robot says "moving", free
  space says nothing moved;
- a track with evidence does not turn static.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zcbf_gym.perception import free_space
from zcbf_gym.perception.free_space import FreeSpaceConfig
from zcbf_gym.perception.kernels import free_space as kernels


@dataclass
class ScanRays:
    """One scan as the free-space test sees it: its rays, its points and their tracks."""

    time: float
    points: np.ndarray
    labels: np.ndarray
    n_clusters: int
    rays: np.ndarray
    geometry: np.ndarray
    parameters: np.ndarray
    # Filled by FreeSpaceMemory.remember: the clusters in the order of their track ids,
    # and those ids (-1 for none).
    track_order: np.ndarray | None = None
    sorted_tracks: np.ndarray | None = None

    def cluster_of(self, ids: np.ndarray) -> np.ndarray:
        """This scan's cluster of each track id in ``ids`` (-1 where it has none)."""
        tracks = self.sorted_tracks
        if tracks is None or tracks.shape[0] == 0:
            return np.full(ids.shape[0], -1, dtype=np.int64)
        position = np.minimum(np.searchsorted(tracks, ids), tracks.shape[0] - 1)
        return np.where(tracks[position] == ids, self.track_order[position], -1)

    def test_inputs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(points, rays, geometry, parameters)`` for
        :func:`~zcbf_gym.perception.free_space.scan_evidence`."""
        return self.points, self.rays, self.geometry, self.parameters


@dataclass
class FreeSpaceCounts:
    """This scan against one reference (``lag`` [s] old).

    ``cluster_judged[j]`` / ``cluster_moved[j]``: the points of cluster ``j`` of this scan
    that the reference judged / saw through (intruding); ``reference_judged[i]`` /
    ``reference_moved[i]``: the points of the reference's cluster ``i`` that this scan
    judged / saw through (vacated), counted per track by :meth:`of_tracks`.
    """

    cluster_judged: np.ndarray
    cluster_moved: np.ndarray
    reference_judged: np.ndarray
    reference_moved: np.ndarray
    lag: float
    reference: ScanRays

    def of_tracks(
        self, ids: np.ndarray, clusters: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(judged, moved, judged in the reference)`` point counts of the tracks
        ``ids`` matched to this scan's ``clusters``: of this scan's and the reference's
        points together, and of the reference's alone."""
        before = self.reference.cluster_of(ids)
        seen = before >= 0
        reference_judged = np.zeros(ids.shape[0], dtype=np.int64)
        reference_moved = np.zeros(ids.shape[0], dtype=np.int64)
        reference_judged[seen] = self.reference_judged[before[seen]]
        reference_moved[seen] = self.reference_moved[before[seen]]
        judged = self.cluster_judged[clusters] + reference_judged
        moved = self.cluster_moved[clusters] + reference_moved
        return judged, moved, reference_judged


class FreeSpaceEvidence:
    """One scan against the references of :class:`FreeSpaceMemory` (computed when asked).

    ``counts(0)``: against the ``lag`` reference, ``counts(1)``: the ``veto_lag`` one;
    ``None`` where there is no such reference. ``cut()``: which of this scan's clusters
    are chunks of a longer surface (:func:`~zcbf_gym.perception.free_space.cut_chunks`).
    """

    def __init__(
        self,
        memory: FreeSpaceMemory,
        current: ScanRays,
        references: list[ScanRays | None],
        dbscan_labels: np.ndarray,
    ) -> None:
        self._memory = memory
        self.compiled = memory.compiled
        self._current = current
        self._references = references
        self._dbscan_labels = dbscan_labels
        self._counts: dict[int, FreeSpaceCounts | None] = {}

    def counts(self, which: int) -> FreeSpaceCounts | None:
        if which not in self._counts:
            reference = self._references[which]
            self._counts[which] = None if reference is None else self._compute(reference)
        return self._counts[which]

    def cut(self) -> np.ndarray:
        current = self._current
        return free_space.cut_chunks(current.labels, current.n_clusters, self._dbscan_labels)

    def _compute(self, reference: ScanRays) -> FreeSpaceCounts:
        current = self._current
        labels = (current.labels, current.n_clusters, reference.labels, reference.n_clusters)
        if self._memory.compiled:
            counts = kernels.scan_evidence(
                *current.test_inputs(), *reference.test_inputs(), *labels
            )
        else:
            counts = free_space.scan_evidence(
                current.test_inputs(), reference.test_inputs(), labels
            )
        return FreeSpaceCounts(*counts, current.time - reference.time, reference)


class FreeSpaceMemory:
    """The scans of the last ``max_lag`` seconds and the evidence of each new one.

    Args:
        config: the free-space parameters.
        backend: ``"numba"`` (the compiled kernels) or ``"numpy"`` (the reference).
    """

    def __init__(self, config: FreeSpaceConfig, backend: str = "numba") -> None:
        self.config = config
        self.compiled = backend == "numba"
        # Scan times are sums of periods: 3 x 0.1 s must count as 0.3 s old.
        self._lags = (config.lag - 1e-6, config.veto_lag - 1e-6)
        # The test's parameters for the last beam spacing (scans of one sensor share it).
        self._increment: float | None = None
        self._parameters = np.zeros(4)
        self.reset()

    def reset(self) -> None:
        """No scans."""
        self._scans: list[ScanRays] = []
        self._current: ScanRays | None = None

    def observe(
        self,
        clusters: tuple[np.ndarray, np.ndarray, int, np.ndarray],
        sweep: tuple[np.ndarray, np.ndarray],
        increment: float,
        time: float,
    ) -> FreeSpaceEvidence:
        """This scan's evidence; call :meth:`remember` with its clusters' track ids after.

        Args:
            clusters: ``(points (p, 2) [m] world frame, labels (p,) (-1 noise),
                n_clusters, dbscan_labels (p,))``: the chunks and the DBSCAN clusters
                they were cut from (:mod:`~zcbf_gym.perception.segmentation`).
            sweep: the scan's ``(rays, geometry)`` (:func:`~zcbf_gym.perception.
                free_space.sweep_rays`).
            increment: the beam spacing [rad].
            time: the scan's time [s].
        """
        points, labels, n_clusters, dbscan_labels = clusters
        if increment != self._increment:
            self._increment, self._parameters = increment, self.config.parameters(increment)
        parameters = self._parameters
        current = ScanRays(float(time), points, labels, n_clusters, *sweep, parameters)
        self._current = current
        references = [self._reference(float(time), lag) for lag in self._lags]
        return FreeSpaceEvidence(self, current, references, dbscan_labels)

    def remember(self, cluster_track_ids: np.ndarray) -> None:
        """Keep the scan of the last :meth:`observe` with the track id of each cluster
        (``-1`` none); drop the scans no later scan can take as a reference."""
        current = self._current
        if current is None:
            return
        current.track_order = np.argsort(cluster_track_ids, kind="stable")
        current.sorted_tracks = cluster_track_ids[current.track_order]
        self._scans.append(current)
        self._current = None
        # The newest scan as old as the longer lag is a reference from now on; older
        # ones are never needed again.
        longest = max(self._lags)
        old = [i for i, scan in enumerate(self._scans) if current.time - scan.time >= longest]
        if old:
            del self._scans[: old[-1]]

    def _reference(self, time: float, lag: float) -> ScanRays | None:
        """The newest scan at least ``lag`` [s] old, ``None`` if none is within
        ``max_lag``."""
        chosen = None
        for scan in self._scans:
            if lag <= time - scan.time <= self.config.max_lag:
                chosen = scan
        return chosen


def verdicts(
    config: FreeSpaceConfig,
    evidence: FreeSpaceEvidence,
    tracks: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None],
    streak: np.ndarray,
    time: float,
    registered: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Combine the free-space ``evidence`` with the registration's verdicts (module
    docstring).

    Args:
        config: the parameters.
        evidence: this scan's (:meth:`FreeSpaceMemory.observe`).
        tracks: the matched tracks' ``(ids, clusters of this scan, centres (r, 2) [m],
            sensor position or None)`` (no veto without the sensor's position).
        streak: ``(r, 2)`` the tracks' first and last times [s] of their present streak
            of evidence (NaN: none).
        time: this scan's time [s].
        registered: ``(turned_dynamic, turned_static, mean_velocity (r, 2) [m/s],
            dynamic)``: the registration's verdicts and window velocity, and the tracks'
            classes before this scan.

    Returns:
        ``(turned_dynamic, turned_static, streak, moved, vetoed)``: the combined
        verdicts, the updated streaks, which tracks showed evidence now and which
        registration verdicts were vetoed.
    """
    ids, clusters, centers, origin = tracks
    turned_dynamic, turned_static, mean_velocity, dynamic = registered
    short = evidence.counts(0)
    if short is not None and evidence.compiled:
        moved, streak, confirmed = kernels.short_evidence(
            ids,
            clusters,
            (
                short.cluster_judged,
                short.cluster_moved,
                short.reference_judged,
                short.reference_moved,
            ),
            (short.reference.sorted_tracks, short.reference.track_order),
            streak,
            time,
            short.lag,
            (config.min_points, config.min_fraction),
        )
    else:
        moved = _evidence(config, short, ids, clusters)[0]
        streak = _extend(streak, moved, time, short.lag if short is not None else 0.0)
        # The evidence must have lasted the reference's age (module docstring).
        lag = short.lag if short is not None else np.inf
        confirmed = moved & (time - streak[:, 0] >= lag - 1e-6)
    vetoed = np.zeros_like(turned_dynamic)
    candidates = turned_dynamic & ~moved
    if config.veto and origin is not None and candidates.any():
        older = evidence.counts(1)
        if older is not None:
            distance = np.hypot(centers[:, 0] - origin[0], centers[:, 1] - origin[1])
            moved_older, judged, judged_reference = _evidence(config, older, ids, clusters)
            speed = np.hypot(mean_velocity[:, 0], mean_velocity[:, 1])
            reach = speed * older.lag
            vetoed = (
                candidates
                & ~moved_older
                & (judged >= config.min_points)
                # A track younger than the reference cannot show what it vacated,
                # unless it is a piece of a longer surface (the rest would have).
                & ((judged_reference > 0) | evidence.cut()[clusters])
                & (reach > config.veto_factor * config.range_margin(distance))
            )
    turned_dynamic = (turned_dynamic & ~vetoed) | (~dynamic & confirmed)
    return turned_dynamic, turned_static & ~moved, streak, moved, vetoed


def _extend(streak: np.ndarray, moved: np.ndarray, time: float, lag: float) -> np.ndarray:
    """Streaks after this scan: one survives scans without evidence for up to ``lag``
    [s] (a fragment missed, an occlusion), which a static object cannot use: it shows no
    evidence at all once the reference is newer than it."""
    first, last = streak[:, 0], streak[:, 1]
    alive = time - last <= lag + 1e-6
    first = np.where(alive, first, np.where(moved, time, np.nan))
    last = np.where(moved, time, last)
    return np.column_stack((first, last))


def _evidence(
    config: FreeSpaceConfig,
    counts: FreeSpaceCounts | None,
    ids: np.ndarray,
    clusters: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(moved, judged points, judged points of the reference)`` of the tracks ``ids``
    against one reference: moved when at least ``min_points`` and ``min_fraction`` of
    the judged points moved."""
    if counts is None:
        none = np.zeros(ids.shape[0], dtype=np.int64)
        return np.zeros(ids.shape[0], dtype=bool), none, none
    judged, moved, judged_reference = counts.of_tracks(ids, clusters)
    evidence = (moved >= config.min_points) & (moved >= config.min_fraction * judged)
    return evidence, judged, judged_reference
