"""Compiled reference scans and point-to-line registration (one call per scan each).

The numpy reference is :mod:`zcbf_gym.perception.registration` (a ``cKDTree`` over all
reference scans, a fixed number of numpy calls per scan) driven by
:meth:`~zcbf_gym.perception.reference_scans.ReferenceScans.measure`; here the same
arithmetic runs point by point, so at 20 obstacles a scan costs microseconds instead of
the numpy calls' overhead.

Storage of the last ``S`` scans (a ring, slot ``s``), filled by :func:`store_reference`:

- ``ring_points (S, C, 6)``: per clustered point (beam order) its outline normal x, y,
  point x, y, ``2 / chord^2`` [1/m^2] and 1 if it may be matched (not an outline end);
- ``ring_count (S,)``: points in the slot;
- ``ring_grid (S, 5)``: ``x0, y0, h, nx, ny`` of a uniform grid of cells of size
  ``h`` [m] over the points (at most ``GRID`` cells a side), the nearest-neighbour index;
- ``ring_cell_start (S, GRID^2 + 1)`` and ``ring_cell_points (S, C)``: the points cell by
  cell (counting sort), cell ``i * ny + j`` from ``ring_cell_start[s, i * ny + j]``.

The nearest neighbour is exact (the grid search stops only when no unvisited cell can
hold a nearer point), and its distances are computed in the coordinates the numpy
reference's tree sees (each reference scan shifted by ``1e6 m`` times its rank), so both
backends pick the same neighbour and the same residuals to rounding. Its cost per query
is at most the points of one scan, so a scan's registration costs at most
``2 iterations x (3 jobs x points) x points`` whatever the number of tracks.
"""

from __future__ import annotations

import math

import numpy as np

from zcbf_gym.common.jit import kernel

GRID = 64
"""Most cells along either side of a reference scan's nearest-neighbour grid."""
CELL_SIZE = 0.1
"""Smallest grid cell [m]: about the size of one obstacle's outline."""
_TRACK_OFFSET = 1.0e6  # the numpy reference's block offset [m] (registration._TRACK_OFFSET)
_REGULARISATION = 1e-2
_MIN_DIRECTION_NORMALS = 1.0
_SEARCH_MARGIN = 1e-6  # [m] > rounding of the shifted distances and of the cell bounds


@kernel
def store_scan(
    points,
    labels,
    slot,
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
def store_reference(
    points, labels, slot, ring_points, ring_count, ring_grid, ring_cell_start, ring_cell_points
):
    """Outline normals (reach 2, as ``registration.outline_normals``) and the grid of
    ``points (m, 2)`` with cluster ``labels (m,)`` (noise, -1, left out) into ring ``slot``.
    The ring holds at least ``m`` points a slot."""
    m = points.shape[0]
    q = 0
    for j in range(m):
        label = labels[j]
        if label < 0:
            continue
        high, low = j, j
        ahead = j + 1 < m and labels[j + 1] == label
        behind = j > 0 and labels[j - 1] == label
        ends = not (ahead and behind)
        if ahead:
            high = j + 1
            if j + 2 < m and labels[j + 2] == label:
                high = j + 2
        if behind:
            low = j - 1
            if j > 1 and labels[j - 2] == label:
                low = j - 2
        tx = points[high, 0] - points[low, 0]
        ty = points[high, 1] - points[low, 1]
        chord = math.hypot(tx, ty)
        scale = max(chord, 1e-12)
        clipped = max(chord, 1e-3)
        row = ring_points[slot, q]
        row[0] = -ty / scale
        row[1] = tx / scale
        row[2] = points[j, 0]
        row[3] = points[j, 1]
        row[4] = 2.0 / (clipped * clipped)
        row[5] = 0.0 if ends else 1.0
        q += 1
    ring_count[slot] = q
    _build_grid(
        ring_points[slot], q, ring_grid[slot], ring_cell_start[slot], ring_cell_points[slot]
    )


@kernel
def _build_grid(table, q, grid, cell_start, cell_points):
    if q == 0:
        grid[:] = 0.0
        grid[2] = 1.0
        cell_start[:] = 0
        return
    x0, y0 = table[0, 2], table[0, 3]
    x1, y1 = x0, y0
    for p in range(q):
        x0, x1 = min(x0, table[p, 2]), max(x1, table[p, 2])
        y0, y1 = min(y0, table[p, 3]), max(y1, table[p, 3])
    h = max(CELL_SIZE, max(x1 - x0, y1 - y0) / (GRID - 1))
    nx = min(int((x1 - x0) / h) + 1, GRID)
    ny = min(int((y1 - y0) / h) + 1, GRID)
    grid[0], grid[1], grid[2], grid[3], grid[4] = x0, y0, h, nx, ny
    cells = np.empty(q, dtype=np.int64)
    cell_start[: nx * ny + 1] = 0
    for p in range(q):
        i = min(int((table[p, 2] - x0) / h), nx - 1)
        j = min(int((table[p, 3] - y0) / h), ny - 1)
        cells[p] = i * ny + j
        cell_start[cells[p] + 1] += 1
    for c in range(nx * ny):
        cell_start[c + 1] += cell_start[c]
    fill = cell_start[: nx * ny].copy()
    for p in range(q):  # in point order: ties keep the lower index first
        cell_points[fill[cells[p]]] = p
        fill[cells[p]] += 1


@kernel
def _cell_index(value, origin, h, n):
    position = (value - origin) / h
    if not position >= 0.0:  # also NaN
        return 0
    if position >= n - 1:
        return n - 1
    return int(position)


@kernel
def nearest(table, count, grid, cell_start, cell_points, qx, qy, offset):
    """Index of the point of one ring slot nearest to the query (``qx`` already shifted by
    ``offset``, as the numpy tree sees it), -1 if the slot is empty."""
    if count == 0:
        return -1
    x0, y0, h = grid[0], grid[1], grid[2]
    nx, ny = int(grid[3]), int(grid[4])
    ux = qx - offset  # the query near the points' own coordinates (for the cells only)
    ci, cj = _cell_index(ux, x0, h, nx), _cell_index(qy, y0, h, ny)
    best, best_index = np.inf, -1
    radius = 0
    while True:
        for i in range(max(ci - radius, 0), min(ci + radius, nx - 1) + 1):
            if i == ci - radius or i == ci + radius:  # a whole column of the ring
                first, last, stride = max(cj - radius, 0), min(cj + radius, ny - 1), 1
            else:  # its two ends
                first, last, stride = cj - radius, cj + radius, 2 * radius
            for j in range(first, last + 1, stride):
                if j < 0 or j >= ny:
                    continue
                cell = i * ny + j
                for k in range(cell_start[cell], cell_start[cell + 1]):
                    p = cell_points[k]
                    dx = qx - (table[p, 2] + offset)
                    dy = qy - table[p, 3]
                    d2 = dx * dx + dy * dy
                    if d2 < best:
                        best, best_index = d2, p
        # Distance to the nearest unvisited cell (none: every cell was visited).
        bound = np.inf
        if ci - radius > 0:
            bound = min(bound, ux - (x0 + (ci - radius) * h))
        if ci + radius < nx - 1:
            bound = min(bound, x0 + (ci + radius + 1) * h - ux)
        if cj - radius > 0:
            bound = min(bound, qy - (y0 + (cj - radius) * h))
        if cj + radius < ny - 1:
            bound = min(bound, y0 + (cj + radius + 1) * h - qy)
        if bound == np.inf:
            return best_index
        bound -= _SEARCH_MARGIN
        if bound > 0.0 and bound * bound > best:
            return best_index
        radius += 1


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
    out,
):
    """Two Gauss-Newton iterations of one job (as ``registration._register_table``): the
    points ``order[first : first + length]`` onto one ring slot; ``out`` gets the
    translation [m] and the last iteration's sums (n_x^2, n_x n_y, n_y^2, count, noise)."""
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
        for k in range(first, first + length):
            p = order[k]
            qx = (points[p, 0] + offset) - tx
            qy = points[p, 1] - ty
            match = nearest(table, count, grid, cell_start, cell_points, qx, qy, offset)
            if match < 0 or table[match, 5] == 0.0:
                continue
            nx, ny = table[match, 0], table[match, 1]
            residual = ((qx - table[match, 2]) - offset) * nx + (qy - table[match, 3]) * ny
            if not abs(residual) <= point_gate:
                continue
            s0 += nx * nx
            s1 += nx * ny
            s2 += ny * ny
            s3 += nx * residual
            s4 += ny * residual
            s5 += 1.0
            s6 += table[match, 4]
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
    """Point indices sorted by cluster (stable) and each cluster's start and length."""
    counts = np.zeros(n_clusters + 1, dtype=np.int64)
    for label in labels:
        if label >= 0:
            counts[label + 1] += 1
    for c in range(n_clusters):
        counts[c + 1] += counts[c]
    first = counts[:n_clusters].copy()
    fill = first.copy()
    order = np.empty(counts[n_clusters], dtype=np.int64)
    for p in range(labels.shape[0]):
        if labels[p] >= 0:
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
    rank = np.cumsum(_present(choice, n_slots)) - 1  # each slot's block in the reference
    order, first, length = _label_runs(labels, n_clusters)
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
def _present(choice, n_slots):
    present = np.zeros(n_slots, dtype=np.int64)
    for slot in choice:
        present[slot] = 1
    return present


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
