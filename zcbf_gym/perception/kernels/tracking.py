"""Compiled bookkeeping of the track table and the static/dynamic vote (steps 3-4).

Numpy references: :func:`zcbf_gym.perception.association.associate` (the gated cost
matrix; the assignment itself stays ``scipy.optimize.linear_sum_assignment``),
:meth:`zcbf_gym.perception.tracking.TrackTable.step` (ages, misses, shape jumps),
:class:`zcbf_gym.perception.motion.MotionEvidence` (window update and vote) and
``LocalPerception._result`` / ``_warm_start``. Each kernel does in one call what the
reference does in ten to thirty small numpy calls, whose overhead (~1 us each) is most
of the time at tens of tracks. Same arithmetic in the same order, so the results agree
to the last bits or nearly (``tests/perception/kernels/test_tracking.py``).
"""

from __future__ import annotations

import numpy as np

from zcbf_gym.common.jit import kernel


@kernel
def gated_cost(track_centers: np.ndarray, detection_centers: np.ndarray, gate: float) -> np.ndarray:
    """``cost (n, m)`` of :func:`associate`: centre distances [m], replaced by
    ``gate * (min(n, m) + 1)`` beyond the gate (so ``cost <= gate`` is "admissible",
    for ``gate > 0``)."""
    n, m = track_centers.shape[0], detection_centers.shape[0]
    cost = np.empty((n, m))
    beyond = gate * (min(n, m) + 1)
    for i in range(n):
        for j in range(m):
            distance = np.hypot(
                track_centers[i, 0] - detection_centers[j, 0],
                track_centers[i, 1] - detection_centers[j, 1],
            )
            cost[i, j] = distance if distance <= gate else beyond
    return cost


@kernel
def match_tracks(
    ellipses: np.ndarray,
    last_detection: np.ndarray,
    ages: np.ndarray,
    missed: np.ndarray,
    is_dynamic: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    detections: np.ndarray,
    shape_jump: float,
    young_age: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Age every track, reset the misses of the matched ``rows`` and give them their
    detections ``cols`` (``ellipses`` and ``last_detection`` rows, in place).

    Returns ``(matched (k, 5), flags (3, k) bool)``: the detections, and per row whether
    a semi-axis changed by more than ``shape_jump`` [m] since the last one (jumped),
    whether the track is younger than ``young_age`` scans, whether it is dynamic (one
    array: every returned array costs about a microsecond to box).
    """
    ages += 1
    missed += 1
    k = rows.shape[0]
    matched = np.empty((k, 5))
    flags = np.empty((3, k), dtype=np.bool_)
    for n in range(k):
        i, j = rows[n], cols[n]
        missed[i] = 0
        change = max(
            abs(detections[j, 2] - last_detection[i, 2]),
            abs(detections[j, 3] - last_detection[i, 3]),
        )
        flags[0, n] = change > shape_jump
        flags[1, n] = ages[i] < young_age
        flags[2, n] = is_dynamic[i]
        for c in range(5):
            matched[n, c] = detections[j, c]
            ellipses[i, c] = detections[j, c]
            last_detection[i, c] = detections[j, c]
    return matched, flags


@kernel
def _is_moving(
    window_sum: np.ndarray, ridge: float, speed_floor: float, chi2_threshold: float
) -> tuple[bool, float, float]:
    """The vote of one window sum (J as xx, xy, yy, then J v) and its mean velocity, as
    ``motion._weighted_mean`` and ``MotionEvidence._is_moving``."""
    xx, xy, yy = window_sum[0] + ridge, window_sum[1], window_sum[2] + ridge
    gx, gy = window_sum[3], window_sum[4]
    determinant = max(xx * yy - xy * xy, 1e-300)
    vx = (yy * gx - xy * gy) / determinant
    vy = (xx * gy - xy * gx) / determinant
    chi2 = vx * gx + vy * gy
    speed = np.sqrt(vx * vx + vy * vy)
    shrink = max(1.0 - speed_floor / max(speed, 1e-12), 0.0)
    return chi2 * shrink * shrink > chi2_threshold, vx, vy


@kernel
def motion_scan(
    evidence: np.ndarray,
    measured: np.ndarray,
    moving_votes: np.ndarray,
    still_votes: np.ndarray,
    slot: int,
    rows: np.ndarray,
    jumped: np.ndarray,
    is_measured: np.ndarray,
    velocity: np.ndarray,
    information: np.ndarray,
    dynamic: np.ndarray,
    parameters: np.ndarray,
    counts: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One scan of :class:`MotionEvidence` in place: clear window ``slot`` of every track,
    clear the windows of the ``jumped`` ``rows``, record the ``is_measured`` velocities
    ``(r, 2)`` with information ``(r, 2, 2)``, vote, and decide.

    ``parameters`` = (ridge, min_dynamic_speed, motion_chi2); ``counts`` =
    (motion_min_scans, dynamic_confirm_scans, static_confirm_scans). ``dynamic (r,)``:
    whether each row is dynamic now.

    Returns ``(turned_dynamic (r,), turned_static (r,), mean_velocity (r, 2))``.
    """
    ridge, speed_floor, chi2_threshold = parameters[0], parameters[1], parameters[2]
    min_scans, dynamic_confirm, static_confirm = counts[0], counts[1], counts[2]
    n_tracks, window = evidence.shape[0], evidence.shape[1]
    # Explicit loops rather than slice assignments: they compile several times faster.
    for i in range(n_tracks):
        measured[i, slot] = False
        for c in range(5):
            evidence[i, slot, c] = 0.0
    r = rows.shape[0]
    turned_dynamic = np.zeros(r, dtype=np.bool_)
    turned_static = np.zeros(r, dtype=np.bool_)
    mean_velocity = np.empty((r, 2))
    total, left_out = np.empty(5), np.empty(5)
    for n in range(r):
        i = rows[n]
        if jumped[n]:
            for w in range(window):
                measured[i, w] = False
                for c in range(5):
                    evidence[i, w, c] = 0.0
        if is_measured[n]:
            vx, vy = velocity[n, 0], velocity[n, 1]
            evidence[i, slot, 0] = information[n, 0, 0]
            evidence[i, slot, 1] = information[n, 0, 1]
            evidence[i, slot, 2] = information[n, 1, 1]
            evidence[i, slot, 3] = information[n, 0, 0] * vx + information[n, 0, 1] * vy
            evidence[i, slot, 4] = information[n, 1, 0] * vx + information[n, 1, 1] * vy
            measured[i, slot] = True
        n_measured = 0
        for c in range(5):
            total[c] = evidence[i, 0, c]
        for w in range(window):
            if w > 0:
                for c in range(5):
                    total[c] += evidence[i, w, c]
            if measured[i, w]:
                n_measured += 1
        moving, vx, vy = _is_moving(total, ridge, speed_floor, chi2_threshold)
        mean_velocity[n, 0], mean_velocity[n, 1] = vx, vy
        for w in range(window):
            if not moving:
                break
            # The window without scan w ("moving" must survive any one bad scan).
            for c in range(5):
                left_out[c] = total[c] - evidence[i, w, c]
            moving = _is_moving(left_out, ridge, speed_floor, chi2_threshold)[0]
        if n_measured >= min_scans:
            # Decided windows count consecutive verdicts; undecided ones hold the votes.
            moving_votes[i] = moving_votes[i] + 1 if moving else 0
            still_votes[i] = 0 if moving else still_votes[i] + 1
        turned_dynamic[n] = not dynamic[n] and moving_votes[i] >= dynamic_confirm
        turned_static[n] = dynamic[n] and still_votes[i] >= static_confirm
    return turned_dynamic, turned_static, mean_velocity


@kernel
def result_arrays(
    ellipses: np.ndarray, is_dynamic: np.ndarray, x: np.ndarray, P: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(ellipses copy (n, 5), velocities (n, 2), accelerations (n, 2), covariances
    (n, 9, 9))`` of the pipeline result: the Kalman estimates, zero for static tracks."""
    n, dim = ellipses.shape[0], P.shape[1]
    copy = np.empty((n, 5))
    velocities = np.zeros((n, 2))
    accelerations = np.zeros((n, 2))
    covariances = np.zeros((n, dim, dim))
    for i in range(n):
        for c in range(5):
            copy[i, c] = ellipses[i, c]
        if is_dynamic[i]:
            for c in range(2):
                velocities[i, c] = x[i, 2 + c]
                accelerations[i, c] = x[i, 4 + c]
            for r in range(dim):
                for c in range(dim):
                    covariances[i, r, c] = P[i, r, c]
    return copy, velocities, accelerations, covariances


@kernel
def nearest_tracks(
    points: np.ndarray,
    labels: np.ndarray,
    n_clusters: int,
    tracks: np.ndarray,
    gate: float,
) -> np.ndarray:
    """``(n_clusters, 5)``: the ellipse of the track nearest to each cluster's centroid,
    NaN where none is within ``gate`` [m] (``LocalPerception._warm_start``)."""
    sums = np.zeros((n_clusters, 2))
    counts = np.zeros(n_clusters)
    for p in range(labels.shape[0]):
        label = labels[p]
        if label >= 0:
            sums[label, 0] += points[p, 0]
            sums[label, 1] += points[p, 1]
            counts[label] += 1.0
    warm = np.full((n_clusters, 5), np.nan)
    for j in range(n_clusters):
        cx = sums[j, 0] / max(counts[j], 1.0)
        cy = sums[j, 1] / max(counts[j], 1.0)
        best, best_distance = -1, np.inf
        for i in range(tracks.shape[0]):
            distance = np.hypot(cx - tracks[i, 0], cy - tracks[i, 1])
            if distance < best_distance:
                best, best_distance = i, distance
        if best >= 0 and best_distance <= gate:
            for c in range(5):
                warm[j, c] = tracks[best, c]
    return warm
