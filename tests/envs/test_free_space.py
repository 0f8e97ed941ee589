"""Free-space grid: rasterization against pymunk, the clearance bound, analytic passages."""

from __future__ import annotations

import numpy as np
import pymunk
import pytest

from zcbf_gym.envs.free_space import FreeSpaceGrid, rasterize_obstacle, rasterize_shape
from zcbf_gym.envs.generator import GeneratorConfig, generate_scenario
from zcbf_gym.envs.geometry import point_clearance, swept_shapes
from zcbf_gym.envs.scenario import (
    Arena,
    Bounce,
    Box,
    Circle,
    Obstacle,
    Orbit,
    Polygon,
    RandomWalk,
    Scenario,
    Waypoints,
)

XS = np.arange(-3.0, 3.0, 0.05) + 0.025
OBSTACLES = [
    Obstacle(Circle(0.3), (0.2, -0.4)),
    Obstacle(Box(0.6, 0.3), (-0.5, 0.7), 0.7),
    Obstacle(Box(0.6, 0.3), (1.0, 1.0), 0.0),
    Obstacle(Polygon([(0.0, -0.3), (0.4, 0.1), (-0.2, 0.35)]), (0.4, 0.2), -1.2),
    Obstacle(Circle(0.2), (0.0, 0.0), motion=Bounce((0.1, 0.05), (-0.5, -1.0, 1.5, 0.5))),
    Obstacle(Box(0.3, 0.2), (0.0, 0.0), 0.4, RandomWalk(0.1, (-1.0, -1.0, 1.0, 1.0))),
    Obstacle(Box(0.3, 0.2), (-1.0, -1.0), 0.4, Waypoints(((1.0, -0.5), (1.5, 1.5)), 0.1)),
]


def reference(obstacle: Obstacle, pad: float) -> np.ndarray:
    body = pymunk.Body(body_type=pymunk.Body.STATIC)
    mask = np.zeros((XS.size, XS.size), dtype=bool)
    for shape in swept_shapes(obstacle, body):
        rasterize_shape(shape, mask, XS, XS, pad)
    return mask


def fast(obstacle: Obstacle, pad: float) -> np.ndarray:
    mask = np.zeros((XS.size, XS.size), dtype=bool)
    rasterize_obstacle(obstacle, mask, XS, XS, pad)
    return mask


@pytest.mark.parametrize("index", range(len(OBSTACLES)))
@pytest.mark.parametrize("pad", [0.0, 0.18, 0.5])
def test_fast_rasterization_equals_the_pymunk_shape_path(index, pad):
    obstacle = OBSTACLES[index]
    expected, got = reference(obstacle, pad), fast(obstacle, pad)
    # Cells exactly on the boundary may round either way.
    assert np.count_nonzero(expected != got) <= 2
    assert expected.any()


@pytest.mark.parametrize("pad", [0.0, 0.18])
def test_orbit_annulus_covers_the_chord_capsules_tightly(pad):
    obstacle = Obstacle(Circle(0.2), (1.2, 0.0), motion=Orbit((0.0, 0.0), 0.1))
    expected, got = reference(obstacle, pad), fast(obstacle, pad)
    assert not np.any(expected & ~got)  # a superset: never optimistic
    assert np.count_nonzero(got) <= 1.05 * np.count_nonzero(expected)


@pytest.mark.parametrize("index", range(4))
def test_rasterized_cells_are_exactly_those_within_pad(index):
    """Compare with pymunk's signed distance at every cell centre."""
    obstacle, pad = OBSTACLES[index], 0.18
    body = pymunk.Body(body_type=pymunk.Body.STATIC)
    shapes = swept_shapes(obstacle, body)
    mask = fast(obstacle, pad)
    rows, cols = np.nonzero(np.ones_like(mask))
    distance = np.array(
        [point_clearance(shapes, (XS[c], XS[r])) for r, c in zip(rows, cols, strict=True)]
    )
    distance = distance.reshape(mask.shape)
    assert np.all(mask[distance < pad - 1e-9])
    assert not np.any(mask[distance > pad + 1e-9])


@pytest.mark.parametrize("seed", range(5))
def test_free_cells_have_the_promised_clearance(seed):
    """Every free centre is > clearance + cell/2 from walls and swept areas (pymunk)."""
    s = generate_scenario(GeneratorConfig(n_static=15, n_dynamic=4), np.random.default_rng(seed))
    grid = FreeSpaceGrid.of_scenario(s)
    body = pymunk.Body(body_type=pymunk.Body.STATIC)
    shapes = [shape for o in s.obstacles for shape in swept_shapes(o, body)]
    rows, cols = np.nonzero(grid.free)
    pick = np.random.default_rng(seed).choice(rows.size, 400, replace=False)
    centres = grid.cell_centers(rows[pick], cols[pick])
    bound = s.clearance + 0.5 * max(grid.dx, grid.dy)
    a = s.arena
    for x, y in centres:
        wall = min(x - a.x_min, a.x_max - x, y - a.y_min, a.y_max - y)
        assert min(wall, point_clearance(shapes, (x, y))) > bound - 1e-9


def _wall_scenario(gap: float) -> Scenario:
    """A row of boxes across the arena at x = 0 with one opening of ``gap`` metres."""
    arena = Arena(-3.0, -2.0, 3.0, 2.0)
    lower = Obstacle(Box(0.2, 2.0 - 0.5 * gap), (0.0, -2.0 + 0.5 * (2.0 - 0.5 * gap)))
    upper = Obstacle(Box(0.2, 2.0 - 0.5 * gap), (0.0, 2.0 - 0.5 * (2.0 - 0.5 * gap)))
    return Scenario(arena, (lower, upper), (-2.0, 0.0, 0.0), ((2.0, 0.0),))


def test_passage_width_decides_connectivity():
    # Robot disc diameter 2 * 0.155 = 0.31 m; the grid may lose up to ~2 cells of width.
    for gap, connected in ((0.25, False), (0.3, False), (0.45, True), (1.0, True)):
        s = _wall_scenario(gap)
        grid = FreeSpaceGrid.of_scenario(s)
        assert grid.connected([s.start[:2], *s.goals]) is connected, gap


def test_closed_wall_separates_and_point_in_obstacle_is_not_connected():
    arena = Arena(-3.0, -2.0, 3.0, 2.0)
    wall = Obstacle(Box(0.2, 4.0), (0.0, 0.0))
    grid = FreeSpaceGrid.build(arena, [wall], 0.155, 0.05)
    assert not grid.connected([(-2.0, 0.0), (2.0, 0.0)])
    assert grid.connected([(-2.0, 0.0), (-2.0, 1.0)])
    assert not grid.connected([(0.0, 0.0)])


def test_moving_obstacles_block_with_their_swept_area():
    arena = Arena(-3.0, -2.0, 3.0, 2.0)
    sweeper = Obstacle(Circle(0.2), (0.0, 0.0), motion=Bounce((0.0, 0.1), (-0.3, -2.0, 0.3, 2.0)))
    grid = FreeSpaceGrid.build(arena, [sweeper], 0.155, 0.05)
    assert not grid.connected([(-2.0, 0.0), (2.0, 0.0)])


def test_grids_beyond_the_cell_cap_are_refused_before_allocation():
    from zcbf_gym.envs.free_space import MAX_GRID_CELLS, grid_cells
    from zcbf_gym.envs.scenario import Arena

    huge = Arena(0.0, 0.0, 1000.0, 1000.0)
    assert grid_cells(huge, 0.05) == 400_000_000 > MAX_GRID_CELLS
    with pytest.raises(ValueError, match=r"FreeSpaceGrid resolution 0\.05 m .* at most 4000000"):
        FreeSpaceGrid.build(huge, (), 0.2, 0.05)
    with pytest.raises(ValueError, match=r"FreeSpaceGrid\.resolution must be finite"):
        FreeSpaceGrid.build(huge, (), 0.2, float("nan"))
    assert FreeSpaceGrid.build(huge, (), 0.2, 1.0).free.shape == (1000, 1000)
