"""Compiled registration references: a scan's outline and nearest-neighbour grid.

The numpy reference keeps each :class:`~zcbf_gym.perception.surfaces.ScanSurface` with
its :func:`~zcbf_gym.perception.registration.reference_table` and one ``cKDTree`` over all
the reference scans of a registration. The compiled backend keeps the last ``S`` scans in
a ring of flat arrays (slot ``s``), filled by :func:`store_reference`:

- ``ring_points (S, C, 6)``: per clustered point (beam order) its outline normal x, y,
  point x, y, ``2 / chord^2`` [1/m^2] and 1 if it may be matched (not an outline end);
- ``ring_count (S,)``: points in the slot;
- ``ring_grid (S, 5)``: ``x0, y0, h, nx, ny`` of a uniform grid of ``nx x ny`` cells of
  size ``h`` [m] over the points (at most ``GRID`` cells a side), the neighbour index;
- ``ring_cell_start (S, GRID^2 + 1)`` and ``ring_cell_points (S, C)``: the points cell by
  cell (counting sort), cell ``i * ny + j`` from ``ring_cell_start[s, i * ny + j]``.

:func:`nearest` is exact (the grid search stops only when no unvisited cell can hold a
nearer point) and computes its distances in the coordinates the numpy reference's tree
sees (each reference scan shifted by ``1e6 m`` times its rank), so both backends pick the
same neighbour (ties aside: exactly equidistant points). A query costs at most the points
of one scan, whatever the number of tracks.
"""

from __future__ import annotations

import math

import numpy as np

from zcbf_gym.common.jit import kernel

GRID = 64
"""Most cells along either side of a reference scan's nearest-neighbour grid."""
CELL_SIZE = 0.5
"""Default smallest grid cell [m]: about one obstacle's outline (see ReferenceScans)."""
_SEARCH_MARGIN = 1e-6  # [m] > rounding of the shifted distances and of the cell bounds


@kernel
def store_reference(
    points,
    labels,
    slot,
    cell_size,
    ring_points,
    ring_count,
    ring_grid,
    ring_cell_start,
    ring_cell_points,
):
    """Outline normals (reach 2, as ``registration.outline_normals``) and the grid (cells
    of at least ``cell_size`` [m]) of ``points (m, 2)`` with cluster ``labels (m,)``
    (noise, -1, left out) into ring ``slot``, which holds at least ``m`` points."""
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
        ring_points[slot],
        q,
        cell_size,
        ring_grid[slot],
        ring_cell_start[slot],
        ring_cell_points[slot],
    )


@kernel
def _build_grid(table, q, cell_size, grid, cell_start, cell_points):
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
    h = max(cell_size, max(x1 - x0, y1 - y0) / (GRID - 1))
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
def nearest(table, count, grid, cell_start, cell_points, qx, qy, offset, out):
    """``out[k]``: index of the point of one ring slot nearest to query ``(qx[k], qy[k])``
    (``qx`` already shifted by ``offset``, as the numpy tree sees it), -1 if the slot is
    empty. All queries of a job in one call: a call per query cost more than the search."""
    if count == 0:
        out[:] = -1
        return
    x0, y0, h = grid[0], grid[1], grid[2]
    nx, ny = int(grid[3]), int(grid[4])
    for q in range(qx.shape[0]):
        ux = qx[q] - offset  # the query near the points' own coordinates (for the cells)
        # Its cell, clamped into the grid (NaN to cell 0).
        fx, fy = (ux - x0) / h, (qy[q] - y0) / h
        ci = 0 if not fx >= 0.0 else (nx - 1 if fx >= nx - 1 else int(fx))
        cj = 0 if not fy >= 0.0 else (ny - 1 if fy >= ny - 1 else int(fy))
        out[q] = _ring_search(
            table, cell_start, cell_points, qx[q], qy[q], offset, ux, x0, y0, h, nx, ny, ci, cj
        )


@kernel
def _ring_search(table, cell_start, cell_points, qx, qy, offset, ux, x0, y0, h, nx, ny, ci, cj):
    """Exact nearest point to one query, ring by ring of cells around its cell."""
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
