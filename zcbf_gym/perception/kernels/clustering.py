"""DBSCAN labels in one compiled call: grid neighbour search plus scikit-learn's expansion.

The numpy "fast" method (:mod:`zcbf_gym.perception.clustering`) spends most of a 360-beam
scan in call overhead: a KD tree, its pair query and a dozen array operations. Here one
kernel does everything with O(m) memory:

1. Points are binned into square cells at least ``neighbour_distance`` wide, so every
   neighbour of a point lies in its own or one of the 8 adjacent cells (found once per
   occupied cell through a hash table of cell keys).
2. Neighbour counts (the point itself included, ``d^2 <= eps^2`` as scikit-learn's and
   cKDTree's radius queries test it) decide the core points.
3. Clusters grow exactly as in scikit-learn's ``dbscan_inner``: points are visited in
   index order, each unlabelled core point seeds the next cluster number, and the
   expansion labels every unlabelled point within reach of a core point of the cluster.
   So clusters are numbered by their lowest core index and a border point shared by two
   clusters goes to the one expanded first -- the semantics documented in
   :mod:`zcbf_gym.perception.clustering`, by construction rather than by emulation.
   (Labelling a point when it is pushed, not when it is popped, keeps the stack at most
   ``m`` long; the set of points a cluster claims is the same.)
"""

from __future__ import annotations

import numpy as np

from zcbf_gym.common.jit import kernel

#: Cells are this much wider than ``neighbour_distance``, so that rounding in the cell
#: index of two points exactly ``neighbour_distance`` apart cannot put them two cells apart.
_CELL_MARGIN = 1e-5
#: At most this many cells along an axis: keeps the cell key far below 2**63 and the
#: rounding of the cell index (relative 2**-52 of it) far below the margin above.
_MAX_CELLS = 2**20


@kernel
def dbscan_labels(points: np.ndarray, neighbour_distance: float, min_points: int) -> np.ndarray:
    """DBSCAN labels of finite ``(m, 2)`` points, identical to scikit-learn's.

    Args:
        points: ``(m, 2)`` finite float64 points [m], m >= 0.
        neighbour_distance: DBSCAN ``eps`` [m], finite and > 0.
        min_points: DBSCAN ``min_samples`` >= 1 (a point counts itself).

    Returns:
        ``(m,)`` int64 labels, ``-1`` for noise, clusters ``0 .. k-1``.
    """
    n = points.shape[0]
    labels = np.full(n, -1, dtype=np.int64)
    if n == 0:
        return labels
    cell_of, by_cell, cell_start, around = _cell_grid(points, neighbour_distance)
    eps2 = neighbour_distance * neighbour_distance
    is_core = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        count = _count_neighbours(
            points, by_cell, cell_start, around[cell_of[i]], i, eps2, min_points
        )
        is_core[i] = count >= min_points
    stack = np.empty(n, dtype=np.int64)
    n_clusters = 0
    for seed in range(n):
        if labels[seed] != -1 or not is_core[seed]:
            continue
        labels[seed] = n_clusters
        stack[0] = seed
        depth = 1
        while depth:
            depth -= 1
            i = stack[depth]
            depth = _claim_neighbours(
                points, by_cell, cell_start, around[cell_of[i]], i, eps2, n_clusters, labels,
                is_core, stack, depth,
            )  # fmt: skip
        n_clusters += 1
    return labels


@kernel
def all_finite(values: np.ndarray) -> bool:
    """Whether no entry of the 2-D array ``values`` is NaN or +-inf."""
    for i in range(values.shape[0]):
        for j in range(values.shape[1]):
            if not np.isfinite(values[i, j]):
                return False
    return True


@kernel
def _cell_grid(
    points: np.ndarray, neighbour_distance: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The points binned in cells: ``(cell of each point, point indices grouped by cell,
    start of each cell's group (n_cells + 1), the 9 cells around each cell (-1: empty))``.

    Occupied cells are found through a hash table of their keys, so memory and time are
    O(m) however far apart the points are (a dense grid over a 30 m scan at 0.15 m would
    have 160 000 cells for 360 points); grouping by cell is a counting sort, since a
    general sort costs more than the rest of the clustering at this size.
    """
    n = points.shape[0]
    x_min, x_max = points[0, 0], points[0, 0]
    y_min, y_max = points[0, 1], points[0, 1]
    for i in range(1, n):
        x_min, x_max = min(x_min, points[i, 0]), max(x_max, points[i, 0])
        y_min, y_max = min(y_min, points[i, 1]), max(y_max, points[i, 1])
    magnitude = max(abs(x_min), abs(x_max), abs(y_min), abs(y_max))
    span = max(x_max - x_min, y_max - y_min)
    # The 1e-9 * magnitude term covers the rounding of x - x_min for far-away points.
    cell = max(neighbour_distance * (1.0 + _CELL_MARGIN), 1e-9 * magnitude, span / _MAX_CELLS)
    finite = np.isfinite(cell)  # else (coordinates near the float limit): one cell
    # Rows shifted by one and spare rows per column, so that row - 1 and row + 1 of a
    # column never alias a cell of the next or previous column.
    width = np.int64(span / cell) + 4 if finite else 3
    bits = 1
    while (1 << bits) < 2 * n:
        bits += 1
    table_key = np.zeros(1 << bits, dtype=np.int64)
    table_cell = np.empty(1 << bits, dtype=np.int64)
    cell_of = np.empty(n, dtype=np.int64)
    cell_key = np.empty(n, dtype=np.int64)
    n_cells = 0
    for i in range(n):
        column, row = 0, 0
        if finite:
            column = np.int64(np.floor((points[i, 0] - x_min) / cell))
            row = np.int64(np.floor((points[i, 1] - y_min) / cell))
        key = column * width + row + 1
        slot = _find(table_key, key, bits)
        if table_key[slot] == 0:
            table_key[slot] = key
            table_cell[slot] = n_cells
            cell_key[n_cells] = key
            n_cells += 1
        cell_of[i] = table_cell[slot]
    cell_start = np.zeros(n_cells + 1, dtype=np.int64)
    for i in range(n):
        cell_start[cell_of[i] + 1] += 1
    for c in range(n_cells):
        cell_start[c + 1] += cell_start[c]
    fill = cell_start[:-1].copy()
    by_cell = np.empty(n, dtype=np.int64)
    for i in range(n):
        by_cell[fill[cell_of[i]]] = i
        fill[cell_of[i]] += 1
    around = np.empty((n_cells, 9), dtype=np.int64)
    for c in range(n_cells):
        for k in range(9):
            key = cell_key[c] + (k // 3 - 1) * width + (k % 3 - 1)
            around[c, k] = -1
            if key >= 1:  # occupied cells have keys >= 1 (and 0 marks an empty slot)
                slot = _find(table_key, key, bits)
                if table_key[slot] == key:
                    around[c, k] = table_cell[slot]
    return cell_of, by_cell, cell_start, around


@kernel
def _find(table_key: np.ndarray, key: int, bits: int) -> int:
    """Slot of ``key`` (>= 1) in the linear-probing table (0: empty slot), or the empty
    slot where it belongs."""
    mask = (1 << bits) - 1
    # Fibonacci hashing: the top bits of key * 2**64 / golden ratio.
    slot = np.int64((np.uint64(key) * np.uint64(0x9E3779B97F4A7C15)) >> np.uint64(64 - bits))
    while table_key[slot] != 0 and table_key[slot] != key:
        slot = (slot + 1) & mask
    return slot


@kernel
def _count_neighbours(
    points: np.ndarray,
    by_cell: np.ndarray,
    cell_start: np.ndarray,
    around: np.ndarray,
    i: int,
    eps2: float,
    enough: int,
) -> int:
    """Points within ``eps`` of point ``i`` (itself included), counted up to ``enough``."""
    x, y = points[i, 0], points[i, 1]
    count = 0
    for c in around:
        if c < 0:
            continue
        for s in range(cell_start[c], cell_start[c + 1]):
            j = by_cell[s]
            dx = x - points[j, 0]
            dy = y - points[j, 1]
            if dx * dx + dy * dy <= eps2:
                count += 1
                if count >= enough:
                    return count
    return count


@kernel
def _claim_neighbours(
    points: np.ndarray,
    by_cell: np.ndarray,
    cell_start: np.ndarray,
    around: np.ndarray,
    i: int,
    eps2: float,
    label: int,
    labels: np.ndarray,
    is_core: np.ndarray,
    stack: np.ndarray,
    depth: int,
) -> int:
    """Label the unlabelled neighbours of core point ``i``; push the core ones. Returns the
    new stack depth."""
    x, y = points[i, 0], points[i, 1]
    for c in around:
        if c < 0:
            continue
        for s in range(cell_start[c], cell_start[c + 1]):
            j = by_cell[s]
            if labels[j] != -1:
                continue
            dx = x - points[j, 0]
            dy = y - points[j, 1]
            if dx * dx + dy * dy <= eps2:
                labels[j] = label
                if is_core[j]:
                    stack[depth] = j
                    depth += 1
    return depth
