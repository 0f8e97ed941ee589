"""One scan's points kept as a registration reference for the tracks.

:class:`ScanSurface` holds a scan's points (world frame, beam order), cluster labels,
the track id, centre and semi-axes of each cluster, and (on demand) the outline normals
:mod:`zcbf_gym.perception.registration` needs. The tracker keeps the last
``motion_span`` of them (the numpy backend; the compiled one copies what it needs of each
into the flat ring of :mod:`zcbf_gym.perception.kernels.surfaces` instead).
"""

from __future__ import annotations

import numpy as np

from zcbf_gym.perception import registration


class ScanSurface:
    """One scan's points (world frame, beam order), a registration reference.

    ``track_ids[j]`` is the track cluster ``j`` was assigned to, ``centers[j]`` and
    ``shapes[j]`` its ellipse centre and semi-axes [m] (set by the tracker); ``time`` [s]
    is the scan's stamp.
    """

    def __init__(
        self, points: np.ndarray, labels: np.ndarray, n_clusters: int, time: float = 0.0
    ) -> None:
        self.time = time
        self.points = points
        self.labels = labels
        self.n_clusters = n_clusters
        self.track_ids = np.zeros(0, dtype=np.int64)
        self.centers = np.zeros((n_clusters, 2))
        self.shapes = np.zeros((n_clusters, 2))
        self._outline: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._reference_table: np.ndarray | None = None

    def outline(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Outline normals, end flags and chords of the points (computed once, on demand)."""
        if self._outline is None:
            self._outline = registration.outline_normals(self.points, self.labels)
        return self._outline

    def reference_table(self) -> np.ndarray:
        """:func:`~zcbf_gym.perception.registration.reference_table` of the scan (computed
        once: the scan is the reference of up to ``motion_span`` later scans)."""
        if self._reference_table is None:
            self._reference_table = registration.reference_table(
                self.points, self.labels, self.outline()
            )
        return self._reference_table

    def label_runs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(order, first, counts)``: the point indices sorted by cluster (stable, so beam
        order within each), and for every cluster ``j`` (not noise) the start and length of
        its run in ``order``."""
        order = np.argsort(self.labels, kind="stable")
        counts = np.bincount(self.labels + 1, minlength=self.n_clusters + 1)
        first = np.cumsum(counts) - counts
        return order, first[1:], counts[1:]

    def cluster_of_tracks(self, ids: np.ndarray) -> np.ndarray:
        """Cluster label of this scan that each track id in ``ids`` was assigned to (-1)."""
        out = np.full(ids.shape[0], -1, dtype=np.int64)
        if self.track_ids.shape[0] == 0:
            return out
        order = np.argsort(self.track_ids)
        position = np.minimum(
            np.searchsorted(self.track_ids, ids, sorter=order), self.track_ids.shape[0] - 1
        )
        found = self.track_ids[order[position]] == ids
        out[found] = order[position[found]]
        return out
