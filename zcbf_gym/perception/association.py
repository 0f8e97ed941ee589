"""Gated Kuhn-Munkres association of track centres with detections (step 3).

The assignment is ``scipy.optimize.linear_sum_assignment`` in both backends (a few
microseconds at tens of tracks); ``compiled=True`` builds the gated cost matrix in one
kernel call (:func:`~zcbf_gym.perception.kernels.tracking.gated_cost`) instead of five
numpy calls, with the same values.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from zcbf_gym.perception.kernels import tracking as kernels


def associate(
    track_centers: np.ndarray,
    detection_centers: np.ndarray,
    gate: float | np.ndarray,
    compiled: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Gated Kuhn-Munkres assignment on centre distances.

    Pairs farther apart than ``gate`` are never matched. Distances above the gate are
    replaced by a cost larger than any sum of admissible ones, so the assignment first
    maximises the number of admissible pairs, then minimises their total distance.

    Args:
        track_centers: ``(n, 2)`` predicted track centres [m].
        detection_centers: ``(m, 2)`` detected ellipse centres [m].
        gate: ``d_max`` [m], one for all tracks or one per track ``(n,)`` (a dynamic
            track's grows with the time since the last scan, a static one's does not).
        compiled: build the cost matrix with the numba kernel (same values).

    Returns:
        ``(rows, cols)``: track ``rows[i]`` continues as detection ``cols[i]``.
    """
    n, m = track_centers.shape[0], detection_centers.shape[0]
    if n == 0 or m == 0:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty
    per_track = np.ndim(gate) == 1
    widest = float(np.max(gate)) if per_track else float(gate)
    beyond = widest * (min(n, m) + 1)
    if compiled:
        cost = kernels.gated_cost(track_centers, detection_centers, widest)
        if per_track:
            cost = np.where(cost <= gate[:, None], cost, beyond)
        rows, cols = linear_sum_assignment(cost)
        keep = cost[rows, cols] <= (gate[rows] if per_track else widest)
        return rows[keep], cols[keep]
    distance = np.hypot(
        track_centers[:, None, 0] - detection_centers[None, :, 0],
        track_centers[:, None, 1] - detection_centers[None, :, 1],
    )
    admissible = distance <= (gate[:, None] if per_track else widest)
    cost = np.where(admissible, distance, beyond)
    rows, cols = linear_sum_assignment(cost)
    keep = admissible[rows, cols]
    return rows[keep], cols[keep]
