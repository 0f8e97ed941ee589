"""One scan's points kept for the surface-motion test and the registration of tracks.

:func:`surface_motion` measures how many of a cluster's points left the outline an
earlier scan showed (the static/dynamic test of :mod:`zcbf_gym.perception.tracking`);
:class:`ScanSurface` holds a scan's points with their KD-tree, labels, track ids and
(on demand) outline normals for :mod:`zcbf_gym.perception.registration`.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from zcbf_gym.perception import registration


class ScanSurface:
    """One scan's points (world frame, beam order) for the surface-motion test.

    ``track_ids[j]`` is the track cluster ``j`` was assigned to (set after the step).
    """

    def __init__(self, points: np.ndarray, labels: np.ndarray, n_clusters: int) -> None:
        self.points = points
        self.labels = labels
        self.n_clusters = n_clusters
        self.tree = cKDTree(points) if points.shape[0] else None
        self.track_ids = np.zeros(0, dtype=np.int64)
        self._outline: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def outline(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Outline normals, end flags and chords of the points (computed once, on demand)."""
        if self._outline is None:
            self._outline = registration.outline_normals(self.points, self.labels)
        return self._outline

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


def surface_motion(
    points: np.ndarray,
    labels: np.ndarray,
    n_clusters: int,
    reference: ScanSurface,
    tolerance: float,
) -> np.ndarray:
    """Share of each cluster's points that lie off a past scan's surface, ``(n_clusters,)``.

    A point is "on" the past surface when it is within ``tolerance`` [m] of the polyline
    through the reference scan's points of one cluster (the nearest reference point and
    its beam-order neighbours in the same cluster). Points of a static obstacle stay on
    its surface however its visible part (and so its ellipse centre) changes; points of an
    obstacle that moved by more than ``tolerance`` normal to its surface do not.
    """
    clustered = labels >= 0
    if n_clusters == 0:
        return np.zeros(0)
    if reference.tree is None or not clustered.any():
        return np.ones(n_clusters)
    query = points[clustered]
    distance, nearest = reference.tree.query(query, k=1)
    ref, ref_labels = reference.points, reference.labels
    # Both beam-order neighbours of the nearest reference point at once: (2, q) segments.
    neighbour = np.stack((np.maximum(nearest - 1, 0), np.minimum(nearest + 1, ref.shape[0] - 1)))
    same = (ref_labels[neighbour] == ref_labels[nearest]) & (ref_labels[nearest] >= 0)
    start = ref[nearest]
    edge = ref[neighbour] - start
    offset = query - start
    length2 = np.maximum(np.einsum("kqi,kqi->kq", edge, edge), 1e-18)
    u = np.clip(np.einsum("qi,kqi->kq", offset, edge) / length2, 0.0, 1.0)
    gap = offset - u[:, :, None] * edge
    to_segment = np.sqrt(np.einsum("kqi,kqi->kq", gap, gap))
    distance = np.minimum(distance, np.where(same, to_segment, np.inf).min(axis=0))
    off = np.bincount(labels[clustered], distance > tolerance, n_clusters)
    count = np.bincount(labels[clustered], minlength=n_clusters)
    return off / np.maximum(count, 1)
