"""Compiled registration references: the stored outline and the grid nearest neighbour.

``zcbf_gym.perception.kernels.surfaces`` must store what ``registration.reference_table``
holds and find the neighbour ``cKDTree`` finds (in the block-shifted coordinates of the
numpy reference), for any point cloud, cell size and query, inside the grid or not.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from zcbf_gym.perception.kernels import surfaces as kernels
from zcbf_gym.perception.registration import outline_normals, reference_table


def _ring(capacity: int) -> tuple[np.ndarray, ...]:
    return (
        np.zeros((1, capacity, 6)),
        np.zeros(1, dtype=np.int64),
        np.zeros((1, 5)),
        np.zeros((1, kernels.GRID**2 + 1), dtype=np.int64),
        np.zeros((1, capacity), dtype=np.int64),
    )


def test_stored_outline_is_the_reference_table() -> None:
    rng = np.random.default_rng(0)
    for m in (1, 2, 5, 40, 300):
        points = rng.normal(size=(m, 2))
        labels = np.repeat(rng.integers(-1, 6, size=m), rng.integers(1, 5, size=m))[:m]
        ring = _ring(m)
        kernels.store_reference(points, labels, 0, kernels.CELL_SIZE, *ring)
        table = reference_table(points, labels, outline_normals(points, labels))
        count = int(ring[1][0])
        assert count == table.shape[0] == np.count_nonzero(labels >= 0)
        stored = ring[0][0, :count]
        np.testing.assert_array_equal(stored[:, :4], table[:, :4])
        np.testing.assert_array_equal(stored[:, 4], table[:, 10])
        np.testing.assert_array_equal(stored[:, 5], table[:, 11])


@pytest.mark.parametrize("seed", range(4))
def test_grid_nearest_neighbour_is_the_trees(seed: int) -> None:
    rng = np.random.default_rng(seed)
    cell = (0.05, 0.25, 1.0, 5.0)[seed]
    for trial in range(40):
        m = int(rng.integers(1, 400))
        # From a cluster of millimetres to a scan of tens of metres, a line or a cloud.
        scale = rng.uniform(0.005, 20.0)
        points = rng.uniform(-1.0, 1.0, size=(m, 2)) * scale
        if trial % 3 == 0:
            points[:, 1] = 0.3 * points[:, 0]
        ring = _ring(m)
        kernels.store_reference(points, np.zeros(m, dtype=np.int64), 0, cell, *ring)
        table, count, grid, start, cells = (part[0] for part in ring)
        queries = rng.uniform(-2.0, 2.0, size=(60, 2)) * scale  # some outside the grid
        offset = 1e6 * (trial % 3)
        shift = np.array([offset, 0.0])
        want = cKDTree(points + shift).query(queries + shift)[1]
        got = np.empty(queries.shape[0], dtype=np.int64)
        kernels.nearest(
            table,
            count,
            grid,
            start,
            cells,
            queries[:, 0] + offset,
            queries[:, 1].copy(),
            offset,
            got,
        )
        np.testing.assert_array_equal(got, want)


def test_an_empty_slot_has_no_neighbour() -> None:
    ring = _ring(4)
    kernels.store_reference(np.zeros((3, 2)), np.full(3, -1), 0, kernels.CELL_SIZE, *ring)
    assert ring[1][0] == 0
    got = np.zeros(2, dtype=np.int64)
    query = np.array([0.0, 1.0])
    kernels.nearest(*(part[0] for part in ring), query, query.copy(), 0.0, got)
    assert got.tolist() == [-1, -1]
