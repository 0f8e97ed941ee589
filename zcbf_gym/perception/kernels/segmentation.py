"""Cluster splitting (:func:`zcbf_gym.perception.segmentation.split_clusters`) in one call.

Same algorithm and the same floating-point operations in the same order as the numpy
reference, so the chunk labels are identical, not merely close: the chunk index is a
``floor`` of an arc length, and a last-bit difference there would move a point to the next
chunk. In particular the arc length is one running sum over the whole chain minus its
value at the run's start (as the reference's ``cumsum``), not a sum restarted per run.

The chain order (clusters by label, each in bearing order, rotated to start after its first
jump) is a stable sort by bearing followed by a stable counting sort by label: the order
of the reference's ``lexsort((bearings, labels))``, ties included.
"""

from __future__ import annotations

import math

import numpy as np

from zcbf_gym.common.jit import kernel


@kernel
def split_labels(
    points: np.ndarray,
    labels: np.ndarray,
    bearings: np.ndarray,
    max_length: float,
    max_gap: float,
) -> tuple[np.ndarray, int]:
    """Chunk labels of every cluster cut into pieces of at most ``max_length`` [m] of path.

    Args:
        points: ``(m, 2)`` world-frame points [m].
        labels: ``(m,)`` int64 cluster labels, ``-1`` noise, clusters ``0 .. k-1``.
        bearings: ``(m,)`` world bearings [rad], the scan order.
        max_length: longest chunk path length [m], > 0.
        max_gap: consecutive points farther apart [m] start a new chunk.

    Returns:
        ``(chunk labels (m,) int64, n_chunks)``, ``-1`` where ``labels`` is ``-1``.
    """
    n_clusters = labels.max() + 1 if labels.shape[0] else 0
    chain = _chain_order(points, labels, bearings, n_clusters, max_gap)
    size = chain.shape[0]
    arc = np.zeros(size)
    run_start = np.ones(size, dtype=np.bool_)
    cumulative = 0.0
    for k in range(1, size):
        step = _distance(points, chain[k - 1], chain[k])
        run_start[k] = labels[chain[k]] != labels[chain[k - 1]] or step > max_gap
        if not run_start[k]:
            cumulative += step
        arc[k] = cumulative
    out = np.full(labels.shape[0], -1, dtype=np.int64)
    n_chunks = 0
    begin = 0
    while begin < size:
        end = begin + 1
        while end < size and not run_start[end]:
            end += 1
        n_chunks = _label_run(chain, arc, begin, end, max_length, n_chunks, out)
        begin = end
    return out, n_chunks


@kernel
def _label_run(
    chain: np.ndarray,
    arc: np.ndarray,
    begin: int,
    end: int,
    max_length: float,
    n_chunks: int,
    out: np.ndarray,
) -> int:
    """Balanced chunks of the run ``chain[begin:end]``, numbered after the ``n_chunks``
    before it; returns the new count. The reference numbers ``offset + chunk`` densely with
    ``np.unique``; runs own disjoint, increasing ranges of those values and a run's chunk
    index never decreases, so dense numbers are simply "one more at each new chunk"."""
    base = arc[begin]
    # arc is non-decreasing along a run, so its largest value is the last one.
    run_length = arc[end - 1] - base
    parts = max(np.ceil(run_length / max_length - 1e-9), 1.0)
    chunk_length = run_length / parts if run_length > 0.0 else 1.0
    previous = -1
    for k in range(begin, end):
        chunk = np.int64(min(np.floor((arc[k] - base) / chunk_length), parts - 1.0))
        if chunk != previous:
            n_chunks += 1
            previous = chunk
        out[chain[k]] = n_chunks - 1
    return n_chunks


@kernel
def _chain_order(
    points: np.ndarray,
    labels: np.ndarray,
    bearings: np.ndarray,
    n_clusters: int,
    max_gap: float,
) -> np.ndarray:
    """Clustered point indices grouped by label, each cluster in bearing order and rotated
    to start after its first jump longer than ``max_gap`` (the wrap-around jump included)."""
    by_bearing = _bearing_order(bearings)
    first = np.zeros(n_clusters + 1, dtype=np.int64)
    for i in range(labels.shape[0]):
        if labels[i] >= 0:
            first[labels[i] + 1] += 1
    first = np.cumsum(first)
    fill = first[:-1].copy()
    order = np.empty(first[-1], dtype=np.int64)
    for i in by_bearing:
        label = labels[i]
        if label >= 0:
            order[fill[label]] = i
            fill[label] += 1
    chain = np.empty_like(order)
    for c in range(n_clusters):
        begin, end = first[c], first[c + 1]
        start = begin
        for p in range(begin, end):
            successor = p + 1 if p + 1 < end else begin
            if _distance(points, order[p], order[successor]) > max_gap:
                start = successor
                break
        size = end - begin
        for p in range(begin, end):
            rank = p - start if p >= start else p - start + size
            chain[begin + rank] = order[p]
    return chain


@kernel
def _bearing_order(bearings: np.ndarray) -> np.ndarray:
    """Indices sorting ``bearings``, ties in index order (a stable sort).

    A scan's bearings are one rotation of a sorted sequence (the beam angles grow, and the
    seam of [0, 2 pi) cuts them once), so the sorted order is found in O(m) by checking
    that; anything else (a clockwise scanner, a sweep over more than a turn) is sorted.
    A tie across the cut would not be in index order, so the cut must be a strict rise.
    """
    n = bearings.shape[0]
    cut = 0
    for i in range(1, n):
        if np.isnan(bearings[i]) or np.isnan(bearings[0]):  # numpy sorts NaN last
            return np.argsort(bearings, kind="mergesort")
        if bearings[i] < bearings[i - 1]:
            if cut:
                return np.argsort(bearings, kind="mergesort")
            cut = i
    if cut and not bearings[n - 1] < bearings[0]:
        return np.argsort(bearings, kind="mergesort")
    order = np.empty(n, dtype=np.int64)
    for k in range(n):
        order[k] = (cut + k) % n
    return order


@kernel
def _distance(points: np.ndarray, i: int, j: int) -> float:
    """Euclidean distance of points ``i`` and ``j`` as the reference computes it:
    ``hypot(p_j - p_i)``."""
    return math.hypot(points[j, 0] - points[i, 0], points[j, 1] - points[i, 1])
