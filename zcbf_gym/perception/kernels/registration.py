"""Compiled point-to-line registration of the tracks (one call per scan).

The numpy reference is :mod:`zcbf_gym.perception.registration` (a ``cKDTree`` over all
reference scans and a fixed number of numpy calls per scan) driven by
:meth:`~zcbf_gym.perception.reference_scans.ReferenceScans.measure`. Here the same
arithmetic runs point by point in the same order on the ring of reference scans of
:mod:`zcbf_gym.perception.kernels.surfaces`: :func:`measure_tracks` is the whole of
``measure``, :func:`store_scan` the whole of ``remember``. Cost per scan: at most
``2 iterations x (3 jobs x points) x points`` of one scan, whatever the number of tracks.
"""

from __future__ import annotations

import math

import numpy as np

from zcbf_gym.common.jit import kernel
from zcbf_gym.perception.kernels.surfaces import nearest, store_reference

_TRACK_OFFSET = 1.0e6  # the numpy reference's block offset [m] (registration._TRACK_OFFSET)
_REGULARISATION = 1e-2
_MIN_DIRECTION_NORMALS = 1.0


@kernel
def store_scan(
    points,
    labels,
    slot,
    cell_size,
    ring_points,
    ring_count,
    ring_grid,
    ring_cell_start,
    ring_cell_points,
    rows,
    cols,
    centers,
    shapes,
    cluster_history,
    ellipse_history,
):
    """:meth:`ReferenceScans.remember` in one call: the scan into ring ``slot``
    (:func:`store_reference`) and track row ``rows[i]`` as its cluster ``cols[i]``, with
    that cluster's centre and semi-axes, into the tracks' history."""
    store_reference(
        points,
        labels,
        slot,
        cell_size,
        ring_points,
        ring_count,
        ring_grid,
        ring_cell_start,
        ring_cell_points,
    )
    cluster_history[:, slot] = -1
    for i in range(rows.shape[0]):
        row, col = rows[i], cols[i]
        cluster_history[row, slot] = col
        ellipse_history[row, slot, 0] = centers[col, 0]
        ellipse_history[row, slot, 1] = centers[col, 1]
        ellipse_history[row, slot, 2] = shapes[col, 0]
        ellipse_history[row, slot, 3] = shapes[col, 1]


@kernel
def _register_job(
    points,
    order,
    first,
    length,
    table,
    count,
    grid,
    cell_start,
    cell_points,
    offset,
    initial_x,
    initial_y,
    params,
    scratch,
    match,
    out,
):
    """Two Gauss-Newton iterations of one job (as ``registration._register_table``): the
    points ``order[first : first + length]`` onto one ring slot; ``out`` gets the
    translation [m] and the last iteration's sums (n_x^2, n_x n_y, n_y^2, count, noise).
    ``scratch (2, >= length)`` and ``match (>= length,)`` hold the queries and matches."""
    gate, final_gate = params[0], params[1]
    tx, ty = initial_x, initial_y
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = 0.0
    for iteration in range(2):
        point_gate = gate
        if iteration == 1:
            step_x, step_y = tx - initial_x, ty - initial_y
            if step_x * step_x + step_y * step_y <= final_gate * final_gate:
                point_gate = min(gate, final_gate)
        s0 = s1 = s2 = s3 = s4 = s5 = s6 = 0.0
        qx, qy, matched = scratch[0, :length], scratch[1, :length], match[:length]
        for k in range(length):
            p = order[first + k]
            qx[k] = (points[p, 0] + offset) - tx
            qy[k] = points[p, 1] - ty
        nearest(table, count, grid, cell_start, cell_points, qx, qy, offset, matched)
        for k in range(length):
            m = matched[k]
            if m < 0 or table[m, 5] == 0.0:
                continue
            nx, ny = table[m, 0], table[m, 1]
            residual = ((qx[k] - table[m, 2]) - offset) * nx + (qy[k] - table[m, 3]) * ny
            if not abs(residual) <= point_gate:
                continue
            s0 += nx * nx
            s1 += nx * ny
            s2 += ny * ny
            s3 += nx * residual
            s4 += ny * residual
            s5 += 1.0
            s6 += table[m, 4]
        axx, ayy = s0 + _REGULARISATION, s2 + _REGULARISATION
        determinant = axx * ayy - s1 * s1
        tx += (ayy * s3 - s1 * s4) / determinant
        ty += (axx * s4 - s1 * s3) / determinant
    out[0], out[1], out[2], out[3], out[4], out[5], out[6] = tx, ty, s0, s1, s2, s5, s6


@kernel
def _uncertainty(sums, std2, covariance, information):
    """``registration._uncertainty`` of one job's sums (n_x^2, n_x n_y, n_y^2, -, noise)."""
    xx, xy, yy, noise = sums[0], sums[1], sums[2], sums[4]
    difference = xx - yy
    mean = 0.5 * (xx + yy)
    radius = math.hypot(0.5 * difference, xy)
    angle = 0.5 * math.atan2(2.0 * xy, difference)
    larger = (mean + radius * 1.0) - std2 * noise
    smaller = (mean + radius * -1.0) - std2 * noise
    larger = 0.0 if larger < 0.0 else larger
    smaller = 0.0 if smaller < 0.0 else smaller
    c, s = math.cos(angle), math.sin(angle)
    _rotate(std2 / (larger + _REGULARISATION), std2 / (smaller + _REGULARISATION), c, s, covariance)
    first = (larger if larger >= _MIN_DIRECTION_NORMALS else 0.0) / std2
    second = (smaller if smaller >= _MIN_DIRECTION_NORMALS else 0.0) / std2
    _rotate(first, second, c, s, information)


@kernel
def _rotate(first, second, c, s, out):
    out[0, 0] = first * c * c + second * s * s
    out[1, 1] = first * s * s + second * c * c
    out[0, 1] = out[1, 0] = (first - second) * c * s


@kernel
def _label_runs(labels, n_clusters):
    """Point indices sorted by cluster (stable) and each cluster's start and length
    (labels outside ``0 .. n_clusters - 1`` left out: no job refers to them)."""
    counts = np.zeros(n_clusters + 1, dtype=np.int64)
    for label in labels:
        if 0 <= label < n_clusters:
            counts[label + 1] += 1
    for c in range(n_clusters):
        counts[c + 1] += counts[c]
    first = counts[:n_clusters].copy()
    fill = first.copy()
    order = np.empty(counts[n_clusters], dtype=np.int64)
    for p in range(labels.shape[0]):
        if 0 <= labels[p] < n_clusters:
            order[fill[labels[p]]] = p
            fill[labels[p]] += 1
    return order, first, counts[1:] - first


@kernel
def plan_jobs(rows, young, dynamic_rows, time, previous, slot_times, kept, cluster_history):
    """The registration jobs of :meth:`ReferenceScans.measure`: every row onto its oldest
    detected reference (else the oldest kept), young rows also onto the previous scan,
    dynamic rows onto the previous scan (the Kalman measurement). Returns ``(job_row,
    choice, n_evidence)``; no jobs if no slot is older than ``time``."""
    r, span = rows.shape[0], slot_times.shape[0]
    order = np.empty(span, dtype=np.int64)
    n_order = 0
    for i in range(span):
        slot = (previous + 1 + i) % span
        if kept[slot] and slot_times[slot] < time:
            order[n_order] = slot
            n_order += 1
    if r == 0 or n_order == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), 0
    oldest = np.full(r, order[0])
    for i in range(r):
        for k in range(n_order):
            if cluster_history[rows[i], order[k]] >= 0:
                oldest[i] = order[k]
                break
    n_second = 0
    for i in range(r):
        n_second += oldest[i] != previous and young[i]
    n_evidence = r + n_second
    job_row = np.empty(n_evidence + np.count_nonzero(dynamic_rows), dtype=np.int64)
    choice = np.full(job_row.shape[0], previous)
    job_row[:r] = np.arange(r)
    choice[:r] = oldest
    k = r
    for i in range(r):
        if oldest[i] != previous and young[i]:
            job_row[k] = i
            k += 1
    for i in range(r):
        if dynamic_rows[i]:
            job_row[k] = i
            k += 1
    return job_row, choice, n_evidence


@kernel
def measure_tracks(
    points,
    labels,
    n_clusters,
    rows,
    young,
    dynamic_rows,
    cols,
    matched,
    jumped,
    time,
    previous,
    slot_times,
    kept,
    cluster_history,
    ellipse_history,
    state,
    ring_points,
    ring_count,
    ring_grid,
    ring_cell_start,
    ring_cell_points,
    params,
):
    """:meth:`ReferenceScans.measure` in one call: plan the jobs, register them, pick the
    evidence and form the Kalman measurement. ``state (n, >= 6)`` are the tracks' Kalman
    states (velocity in columns 2-3, acceleration in 4-5 [m/s, m/s^2]), whose predicted
    displacement ``TrackFilters.displacement`` starts the dynamic rows' jobs; ``params`` =
    (gate, final gate [m], final gate^2, residual_std^2 [m^2], centre information
    [1/m^2], shape tolerance [m], thin ratio).
    Returns what ``measure`` returns."""
    r, n_slots = rows.shape[0], slot_times.shape[0]
    job_row, choice, n_evidence = plan_jobs(
        rows, young, dynamic_rows, time, previous, slot_times, kept, cluster_history
    )
    n_jobs = job_row.shape[0]
    n_dynamic = np.count_nonzero(dynamic_rows)
    evidence_velocity = np.zeros((r, 2))
    evidence_information = np.zeros((r, 2, 2))
    measured = np.zeros(r, dtype=np.bool_)
    kalman_velocity = np.zeros((n_dynamic, 2))
    kalman_covariance = np.zeros((n_dynamic, 2, 2))
    registered = np.zeros(n_dynamic, dtype=np.bool_)
    if n_jobs == 0:
        return (
            evidence_velocity,
            evidence_information,
            measured,
            kalman_velocity,
            kalman_covariance,
            registered,
        )
    present = np.zeros(n_slots, dtype=np.int64)
    present[choice] = 1
    rank = np.cumsum(present) - 1  # each slot's block in the numpy reference's tree
    order, first, length = _label_runs(labels, n_clusters)
    longest = length.max() if n_clusters else 0
    scratch, match = np.empty((2, longest)), np.empty(longest, dtype=np.int64)
    sums = np.zeros((n_jobs, 7))
    covariance = np.zeros((n_jobs, 2, 2))
    information = np.zeros((n_jobs, 2, 2))
    valid = np.zeros(n_jobs, dtype=np.bool_)
    span = time - slot_times[choice]
    for j in range(n_jobs):
        i, slot = job_row[j], choice[j]
        initial_x = initial_y = 0.0
        if dynamic_rows[i]:  # (v - a dt / 2) dt, as TrackFilters.displacement
            dt, half_dt = span[j], 0.5 * span[j]
            initial_x = (state[rows[i], 2] - half_dt * state[rows[i], 4]) * dt
            initial_y = (state[rows[i], 3] - half_dt * state[rows[i], 5]) * dt
        _register_job(
            points,
            order,
            first[cols[i]],
            length[cols[i]],
            ring_points[slot],
            ring_count[slot],
            ring_grid[slot],
            ring_cell_start[slot],
            ring_cell_points[slot],
            _TRACK_OFFSET * rank[slot],
            initial_x,
            initial_y,
            params,
            scratch,
            match,
            sums[j],
        )
        valid[j] = sums[j, 5] >= (4.0 if j < n_evidence else 6.0) and not jumped[i]
        _uncertainty(sums[j, 2:], params[3], covariance[j], information[j])
    retry = np.full(r, -1)
    for j in range(r, n_evidence):
        retry[job_row[j]] = j
    for i in range(r):
        pick = i
        if retry[i] >= 0 and not valid[i] and valid[retry[i]]:
            pick = retry[i]
        _evidence(
            i,
            pick,
            valid[pick],
            span[pick],
            rows[i],
            choice[pick],
            matched[i],
            jumped[i],
            sums[pick],
            information[pick],
            cluster_history,
            ellipse_history,
            params,
            evidence_velocity[i],
            evidence_information[i],
            measured,
        )
    for k in range(n_dynamic):
        j = n_evidence + k
        kalman_velocity[k, 0] = sums[j, 0] / span[j]
        kalman_velocity[k, 1] = sums[j, 1] / span[j]
        kalman_covariance[k] = covariance[j] / (span[j] * span[j])
        registered[k] = valid[j]
    return (
        evidence_velocity,
        evidence_information,
        measured,
        kalman_velocity,
        kalman_covariance,
        registered,
    )


@kernel
def _evidence(
    i,
    pick,
    picked,
    span,
    track,
    slot,
    ellipse,
    jumped,
    sums,
    information,
    cluster_history,
    ellipse_history,
    params,
    velocity,
    out,
    measured,
):
    """One row's evidence: the picked registration, else the centre shift since the
    reference (``ReferenceScans._center_shift_information``), then
    ``normal_only_if_thin``."""
    past = ellipse_history[track, slot]
    shape_change = max(abs(ellipse[2] - past[2]), abs(ellipse[3] - past[3]))
    has_center = cluster_history[track, slot] >= 0 and shape_change <= params[5]
    cos_t, sin_t = math.cos(ellipse[4]), math.sin(ellipse[4])
    if picked:
        velocity[0], velocity[1] = sums[0], sums[1]
        out[:] = information
    else:
        velocity[0], velocity[1] = ellipse[0] - past[0], ellipse[1] - past[1]
        ratio = ellipse[3] / ellipse[2]
        _rotate(params[4] * (ratio * ratio), params[4], cos_t, sin_t, out)
    velocity[0] /= span
    velocity[1] /= span
    out[:] *= span * span
    measured[i] = (picked or has_center) and not jumped
    if ellipse[3] < params[6] * ellipse[2]:
        nx, ny = -sin_t, cos_t
        along_normal = nx * nx * out[0, 0] + 2.0 * nx * ny * out[0, 1] + ny * ny * out[1, 1]
        out[0, 0] = along_normal * nx * nx
        out[1, 1] = along_normal * ny * ny
        out[0, 1] = out[1, 0] = along_normal * nx * ny
        normal_speed = nx * velocity[0] + ny * velocity[1]
        velocity[0], velocity[1] = normal_speed * nx, normal_speed * ny
