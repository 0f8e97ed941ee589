"""The free-space test of :mod:`zcbf_gym.perception.free_space`, compiled.

One pass over the queries with the reference's floating-point operations in the same
order (``np.arctan2`` agrees with numba's bit for bit), a loop over each query's window
instead of the reference's loop over window offsets for all queries at once, so the
flags are the reference's (``tests/perception/test_free_space.py``).
"""

from __future__ import annotations

import math

import numpy as np

from zcbf_gym.common.jit import kernel

MAX_HALF_WINDOW = math.pi / 8.0
MAX_WINDOW_RAYS = 256
MAX_TURNS = 1.25
MIN_STEP = 1e-12
TWO_PI = 2.0 * math.pi


@kernel
def see_through(
    points: np.ndarray, rays: np.ndarray, geometry: np.ndarray, parameters: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(judged (q,), moved (q,))`` of ``points (q, 2)`` against the rays of
    :func:`~zcbf_gym.perception.free_space.sweep_rays`; see the numpy reference."""
    n, q = rays.shape[0], points.shape[0]
    bearing, step = geometry[0], geometry[1]
    magnitude = abs(step)
    degenerate = not magnitude > MIN_STEP
    if degenerate:
        step = magnitude = 1.0
    middle = 0.5 * (n - 1)
    moving = geometry[4] != 0.0 or geometry[5] != 0.0
    wraps = degenerate or n * magnitude > MAX_TURNS * TWO_PI
    # A ray passes the query by the margin when rays[i] > d (1 + per_metre) + margin, d
    # the query's distance from the ray's origin: compared squared, without a root.
    scale = 1.0 + parameters[3]
    judged = np.zeros(q, dtype=np.bool_)
    moved = np.zeros(q, dtype=np.bool_)
    for k in range(q):
        # The beam nearest the bearing from mid-sweep, then the bearing from its origin
        # (the same when the sweep does not move).
        dx = points[k, 0] - (geometry[2] + middle * geometry[4])
        dy = points[k, 1] - (geometry[3] + middle * geometry[5])
        beta = np.arctan2(dy, dx)
        if moving:
            delta = beta - bearing if step > 0.0 else bearing - beta
            beam = math.floor((delta - TWO_PI * math.floor(delta / TWO_PI)) / magnitude)
            beam = min(max(beam, 0.0), n - 1.0)
            dx = points[k, 0] - (geometry[2] + beam * geometry[4])
            dy = points[k, 1] - (geometry[3] + beam * geometry[5])
            beta = np.arctan2(dy, dx)
        distance = math.sqrt(dx * dx + dy * dy)
        half = min(parameters[0] + parameters[1] / max(distance, 1e-6), MAX_HALF_WINDOW)
        delta = beta - bearing if step > 0.0 else bearing - beta
        delta = delta - TWO_PI * math.floor(delta / TWO_PI)
        below = above = False
        passes = True
        for turn in range(2):
            u = delta / magnitude if turn == 0 else (delta - TWO_PI) / magnitude
            lo = math.ceil(min(max(u - half / magnitude, -1.0), n))
            hi = math.floor(min(max(u + half / magnitude, -1.0), n))
            if hi - lo >= MAX_WINDOW_RAYS or wraps:
                continue
            lo, hi = max(lo, 0), min(hi, n - 1)
            for i in range(lo, hi + 1):
                below = below or i <= u
                above = above or i >= u
                if not passes:
                    continue
                rx = points[k, 0] - (geometry[2] + i * geometry[4])
                ry = points[k, 1] - (geometry[3] + i * geometry[5])
                reach = (rays[i] - parameters[2]) / scale
                if not (reach > 0.0 and reach * reach > rx * rx + ry * ry):
                    passes = False
        judged[k] = below and above
        moved[k] = judged[k] and passes
    return judged, moved


@kernel
def scan_evidence(
    points: np.ndarray,
    rays: np.ndarray,
    geometry: np.ndarray,
    parameters: np.ndarray,
    reference_points: np.ndarray,
    reference_rays: np.ndarray,
    reference_geometry: np.ndarray,
    reference_parameters: np.ndarray,
    labels: np.ndarray,
    n_clusters: int,
    reference_labels: np.ndarray,
    n_reference_clusters: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Both directions of the test and the clusters' counts in one call; see
    :func:`zcbf_gym.perception.free_space.scan_evidence`."""
    judged, moved = see_through(points, reference_rays, reference_geometry, reference_parameters)
    cluster_judged, cluster_moved = _cluster_counts(labels, n_clusters, judged, moved)
    judged, moved = see_through(reference_points, rays, geometry, parameters)
    back_judged, back_moved = _cluster_counts(reference_labels, n_reference_clusters, judged, moved)
    return cluster_judged, cluster_moved, back_judged, back_moved


@kernel
def _cluster_counts(
    labels: np.ndarray, n_clusters: int, judged: np.ndarray, moved: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    judged_counts = np.zeros(n_clusters, dtype=np.int64)
    moved_counts = np.zeros(n_clusters, dtype=np.int64)
    for i in range(labels.shape[0]):
        label = labels[i]
        if label >= 0:
            judged_counts[label] += judged[i]
            moved_counts[label] += moved[i]
    return judged_counts, moved_counts


@kernel
def sweep_rays(
    ranges: np.ndarray,
    range_min: float,
    range_max: float,
    angle_min: float,
    increment: float,
    pose: np.ndarray,
    motion: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`zcbf_gym.perception.free_space.sweep_rays`, compiled."""
    n = ranges.shape[0]
    rays = np.empty(n)
    for i in range(n):
        r = ranges[i]
        if r >= range_min and r <= range_max:
            rays[i] = r
        elif r > range_max:
            rays[i] = range_max
        else:
            rays[i] = 0.0
    geometry = np.empty(6)
    bearing, step = angle_min + pose[2], increment
    x, y, step_x, step_y = pose[0], pose[1], 0.0, 0.0
    if motion.shape[0]:
        first_offset, time_increment = motion[3], motion[4]
        bearing += motion[2] * first_offset
        step += motion[2] * time_increment
        x, y = x + motion[0] * first_offset, y + motion[1] * first_offset
        step_x, step_y = motion[0] * time_increment, motion[1] * time_increment
    geometry[0], geometry[1], geometry[2] = bearing, step, x
    geometry[3], geometry[4], geometry[5] = y, step_x, step_y
    return rays, geometry


@kernel
def short_evidence(
    ids: np.ndarray,
    clusters: np.ndarray,
    counts: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    reference_tracks: tuple[np.ndarray, np.ndarray],
    streak: np.ndarray,
    time: float,
    lag: float,
    thresholds: tuple[int, float],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The tracks' evidence against the ``lag`` reference, their streaks and which are
    confirmed, in one pass; see :func:`zcbf_gym.perception.free_space_evidence.verdicts`
    (``counts``: this scan's clusters' judged and moved points, the reference's;
    ``reference_tracks``: the reference's sorted track ids and their clusters)."""
    cluster_judged, cluster_moved, reference_judged, reference_moved = counts
    sorted_tracks, track_order = reference_tracks
    min_points, min_fraction = thresholds
    r, n_reference = ids.shape[0], sorted_tracks.shape[0]
    moved = np.zeros(r, dtype=np.bool_)
    confirmed = np.zeros(r, dtype=np.bool_)
    out = np.empty((r, 2))
    for k in range(r):
        judged = cluster_judged[clusters[k]]
        count = cluster_moved[clusters[k]]
        if n_reference > 0:
            position = min(np.searchsorted(sorted_tracks, ids[k]), n_reference - 1)
            if sorted_tracks[position] == ids[k]:
                judged += reference_judged[track_order[position]]
                count += reference_moved[track_order[position]]
        evidence = count >= min_points and count >= min_fraction * judged
        first, last = streak[k, 0], streak[k, 1]
        if not time - last <= lag + 1e-6:
            first = time if evidence else np.nan
        if evidence:
            last = time
        out[k, 0], out[k, 1] = first, last
        moved[k] = evidence
        confirmed[k] = evidence and time - first >= lag - 1e-6
    return moved, out, confirmed
