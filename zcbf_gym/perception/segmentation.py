"""Split long clusters into chunks of bounded path length (between steps 1 and 2).

Deviation from the paper. Algorithm 1 fits one minimum bounding ellipse to each DBSCAN
cluster. In the paper's scenes no wall is in range, so clusters are compact obstacles. In
an arena, DBSCAN joins the walls through the corners into one L-, U- or ring-shaped
cluster, and the ellipse of such a cluster covers the open interior -- often the robot
itself, so its barrier is negative at rest and the safety QP is infeasible. Here every
cluster is cut, along its points in scan order, into chunks of at most
``max_segment_length`` [m] of path length (the sum of the distances between consecutive
points). A chunk's points then lie within ``max_segment_length`` of each other, so its
ellipse hugs a short piece of wall; a compact obstacle (path length below the limit) is
left as it is. A straight wall chunk gives a thin ellipse; a chunk round a corner bulges
into the corner by about a third of its leg lengths, so shorter chunks bound the
bulge more tightly at the price of more tracks.

Scan order is the bearing of each point's beam in the world frame (sensor angle plus
heading, in ``[0, 2 pi)``), so the order is cyclic: a cluster that straddles the
bearing seam is re-opened at its largest spatial jump (a real gap between two parts of
the cluster) instead, and a closed ring (the robot inside a room whose walls are all in
range) is opened at world bearing 0, a start that does not move with the robot's heading.
Consecutive points of one cluster farther apart than ``max_gap`` also start a new chunk:
DBSCAN joined them through other points, not to each other.

Chunks are balanced: a run of path length ``S`` becomes ``ceil(S / L)`` chunks of length
``S / ceil(S / L)`` each (between ``L / 2`` and ``L``), so that no sliver is left at the
end. The labels are renumbered ``0 .. k-1`` in order of (original label, position along
the cluster); noise (``-1``) stays noise and no point is lost.

Two implementations with identical output, chosen by ``backend``: ``"numba"`` (default,
one compiled call, :func:`zcbf_gym.perception.kernels.segmentation.split_labels`: 11 us
against 157 us per 360-beam scan with 20 obstacles, ``scripts/benchmark_perception_front.py``)
and ``"numpy"``, the reference below.
"""

from __future__ import annotations

import numpy as np

from zcbf_gym.common.validation import check_choice
from zcbf_gym.perception.kernels.segmentation import split_labels

TWO_PI = 2.0 * np.pi
SEGMENTATION_BACKENDS = ("numba", "numpy")


def beam_bearings(beam_angles: np.ndarray, heading: float) -> np.ndarray:
    """World-frame bearings in ``[0, 2 pi)`` of beams at sensor angles ``beam_angles`` [rad]."""
    return np.mod(np.asarray(beam_angles, dtype=np.float64) + heading, TWO_PI)


def split_clusters(
    points: np.ndarray,
    labels: np.ndarray,
    bearings: np.ndarray,
    max_length: float | None,
    max_gap: float,
    backend: str = "numba",
) -> tuple[np.ndarray, int]:
    """Cut every cluster into chunks of at most ``max_length`` [m] of path length.

    Args:
        points: ``(m, 2)`` float64 scan points [m] in the world frame.
        labels: ``(m,)`` int cluster labels (``-1`` noise), clusters ``0 .. k-1``.
        bearings: ``(m,)`` float64 world-frame beam bearing of each point [rad] in ``[0, 2 pi)``
            (:func:`beam_bearings`); it defines the scan order.
        max_length: the largest path length [m] of one chunk (> 0); ``None`` or ``0``
            returns the labels unchanged.
        max_gap: consecutive points of a cluster farther apart than this [m] (> 0) start a
            new chunk.
        backend: one of :data:`SEGMENTATION_BACKENDS`.

    Returns:
        ``(new_labels (m,) int64, n_chunks)``: chunk labels ``0 .. n_chunks-1``, ``-1`` for
        the noise points of ``labels``.
    """
    check_choice("", "backend", backend, SEGMENTATION_BACKENDS)
    points = np.asarray(points, dtype=np.float64)
    labels = np.asarray(labels, dtype=np.int64)
    bearings = np.asarray(bearings, dtype=np.float64)
    n = labels.shape[0]
    # The kernel does not check bounds: mismatched lengths must not reach it.
    if labels.ndim != 1 or points.shape != (n, 2) or bearings.shape != (n,):
        raise ValueError(
            "split_clusters needs points (m, 2), labels (m,) and bearings (m,), got "
            f"{points.shape}, {labels.shape} and {bearings.shape}"
        )
    if backend == "numba":
        if not max_length:
            return labels, int(labels.max()) + 1 if n else 0
        # The kernel counts the clusters itself: labels.max() alone costs ~2 us.
        return split_labels(points, labels, bearings, float(max_length), float(max_gap))
    n_clusters = int(labels.max()) + 1 if n else 0
    if not max_length or n_clusters <= 0:
        return labels, n_clusters
    clustered = np.flatnonzero(labels >= 0)
    chain = _cyclic_chain_order(points, labels, bearings, clustered, max_gap)
    lab = labels[chain]
    chain_points = points[chain]
    step = np.hypot(*(chain_points[1:] - chain_points[:-1]).T)
    run_start = np.ones(chain.shape[0], dtype=bool)
    run_start[1:] = (lab[1:] != lab[:-1]) | (step > max_gap)
    arc = np.zeros(chain.shape[0])
    arc[1:] = np.cumsum(np.where(run_start[1:], 0.0, step))
    first = np.flatnonzero(run_start)
    run_of = np.cumsum(run_start) - 1
    # Arc length restarts at every run: subtract the run's starting offset.
    arc -= arc[first][run_of]
    run_length = np.maximum.reduceat(arc, first)
    n_chunks = np.maximum(np.ceil(run_length / max_length - 1e-9), 1.0)
    chunk_length = np.where(run_length > 0.0, run_length / n_chunks, 1.0)
    chunk = np.minimum(np.floor(arc / chunk_length[run_of]), n_chunks[run_of] - 1)
    offset = np.concatenate(([0.0], np.cumsum(n_chunks)[:-1]))
    # A chunk can be empty only when one step exceeds a chunk's length: renumber densely.
    unique, dense = np.unique(offset[run_of] + chunk, return_inverse=True)
    out = np.full(labels.shape[0], -1, dtype=np.int64)
    out[chain] = dense
    return out, int(unique.shape[0])


def _cyclic_chain_order(
    points: np.ndarray,
    labels: np.ndarray,
    bearings: np.ndarray,
    clustered: np.ndarray,
    max_gap: float,
) -> np.ndarray:
    """Indices of the clustered points, grouped by label, each cluster in scan order.

    Each cluster is sorted by bearing and then rotated so that it starts right after its
    first jump longer than ``max_gap`` (including the jump from its last point back to its
    first); a cluster without such a jump (a closed ring) starts at bearing 0.
    """
    lab = labels[clustered]
    order = clustered[np.lexsort((bearings[clustered], lab))]
    lab = labels[order]
    size = order.shape[0]
    is_first = np.ones(size, dtype=bool)
    is_first[1:] = lab[1:] != lab[:-1]
    first = np.flatnonzero(is_first)
    last = np.append(first[1:], size) - 1
    cluster_of = np.cumsum(is_first) - 1
    successor = np.arange(1, size + 1)
    successor[last] = first
    sorted_points = points[order]
    jump = np.hypot(*(sorted_points[successor] - sorted_points).T) > max_gap
    if not jump.any():
        return order
    position = np.arange(size)
    # First jump of each cluster (size if none): the chain starts at its successor.
    first_jump = np.minimum.reduceat(np.where(jump, position, size), first)
    has_jump = first_jump < size
    start = first.copy()
    start[has_jump] = successor[first_jump[has_jump]]
    cluster_size = last - first + 1
    rank = np.mod(position - start[cluster_of], cluster_size[cluster_of])
    rotated = np.empty(size, dtype=np.int64)
    rotated[first[cluster_of] + rank] = order
    return rotated
