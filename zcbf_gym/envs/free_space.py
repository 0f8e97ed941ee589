"""A conservative occupancy grid of where the robot disc fits, and its connected parts.

Used by the generator to draw starts and goals that are certainly reachable, and by the
tests to check the named layouts the same way. The geometry comes from pymunk shapes
(:mod:`zcbf_gym.envs.geometry`); scipy does the distance transform and the labelling.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pymunk
from scipy import ndimage

from zcbf_gym.common.validation import POSITIVE, check_real
from zcbf_gym.envs.shapes import Box, Circle, body_half_extents, world_vertices
from zcbf_gym.envs.swept_area import box_distance, polygon_distance, segment_distance

if TYPE_CHECKING:
    from zcbf_gym.envs.scenario import Arena, Obstacle, Scenario

MAX_GRID_CELLS = 4_000_000
"""Most cells of a grid (a 100 m x 100 m arena at 0.05 m, ~100 MB of arrays while it is
built): a 1000 m arena or a 0.1 mm resolution would need many GiB and minutes, so they
are refused before anything is allocated."""


def grid_cells(arena: Arena, resolution: float) -> int:
    """Number of cells of the grid of ``arena`` at ``resolution`` [m]."""
    nx = max(1, math.ceil(arena.width / resolution - 1e-9))
    ny = max(1, math.ceil(arena.height / resolution - 1e-9))
    return nx * ny


@dataclass(frozen=True, eq=False)
class FreeSpaceGrid:
    """Cells where the robot disc certainly fits, and their connected components.

    Cell ``(row, col)`` has its centre at ``(x_min + (col + 0.5) dx, y_min + (row + 0.5)
    dy)``. A cell is *free* when its centre is more than ``clearance + max(dx, dy) / 2``
    [m] from every wall and shape (exact distances: shapes are rasterized inflated by
    that amount). Every point of the straight segment between two 4-neighbouring free
    centres is then more than ``clearance`` from everything, so free and connected on
    the grid implies connected in the plane for a disc of radius ``clearance``. The
    converse can fail only for passages less than one cell wider than the limit.

    Build it with :meth:`build`.
    """

    arena: Arena
    clearance: float
    dx: float
    dy: float
    free: np.ndarray
    labels: np.ndarray

    @classmethod
    def build(
        cls,
        arena: Arena,
        obstacles: Sequence[Obstacle],
        clearance: float,
        resolution: float,
        shapes: Sequence[pymunk.Shape] = (),
    ) -> FreeSpaceGrid:
        """Rasterize the obstacles (static ones and the swept areas of moving ones) and
        any extra ``shapes``, and label the free cells.

        Args:
            arena: the walled arena.
            obstacles: obstacles counted as occupied with their whole swept area
                (:func:`rasterize_obstacle`).
            clearance: required free radius [m] around the robot centre (> 0).
            resolution: cell size [m] (> 0; the arena is split into whole cells of about
                this size, at most :data:`MAX_GRID_CELLS` of them).
            shapes: extra pymunk shapes (world frame) counted as occupied.

        Raises:
            TypeError: for a resolution that is not a real number.
            ValueError: for a resolution that is not finite and > 0 or a grid of more
                than :data:`MAX_GRID_CELLS` cells.
        """
        resolution = check_real("FreeSpaceGrid", "resolution", resolution, **POSITIVE)
        cells = grid_cells(arena, resolution)
        if cells > MAX_GRID_CELLS:
            raise ValueError(
                f"FreeSpaceGrid resolution {resolution} m on a {arena.width} m x "
                f"{arena.height} m arena gives {cells:.3g} cells; at most {MAX_GRID_CELLS} "
                f"are allowed (resolution >= "
                f"{math.sqrt(arena.width * arena.height / MAX_GRID_CELLS):.3g} m)"
            )
        nx = max(1, math.ceil(arena.width / resolution - 1e-9))
        ny = max(1, math.ceil(arena.height / resolution - 1e-9))
        dx, dy = arena.width / nx, arena.height / ny
        pad = clearance + 0.5 * max(dx, dy)
        xs = arena.x_min + (np.arange(nx) + 0.5) * dx
        ys = arena.y_min + (np.arange(ny) + 0.5) * dy
        occupied = np.zeros((ny, nx), dtype=bool)
        occupied[:, (xs - arena.x_min <= pad) | (arena.x_max - xs <= pad)] = True
        occupied[(ys - arena.y_min <= pad) | (arena.y_max - ys <= pad), :] = True
        for obstacle in obstacles:
            rasterize_obstacle(obstacle, occupied, xs, ys, pad)
        for shape in shapes:
            rasterize_shape(shape, occupied, xs, ys, pad)
        free = ~occupied
        labels, _ = ndimage.label(free)
        return cls(arena=arena, clearance=clearance, dx=dx, dy=dy, free=free, labels=labels)

    @classmethod
    def of_scenario(cls, scenario: Scenario, resolution: float = 0.05) -> FreeSpaceGrid:
        """The grid of a scenario: static obstacles and swept areas of moving ones are
        occupied; the clearance is the scenario's ``robot_radius + clearance_margin``."""
        return cls.build(scenario.arena, scenario.obstacles, scenario.clearance, resolution)

    def cell_of(self, point: Sequence[float]) -> tuple[int, int]:
        """``(row, col)`` of the cell holding ``point`` [m] (clipped to the grid)."""
        col = int((point[0] - self.arena.x_min) / self.dx)
        row = int((point[1] - self.arena.y_min) / self.dy)
        ny, nx = self.free.shape
        return (min(max(row, 0), ny - 1), min(max(col, 0), nx - 1))

    def cell_centers(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """World coordinates ``(k, 2)`` [m] of the given cells' centres."""
        x = self.arena.x_min + (cols + 0.5) * self.dx
        y = self.arena.y_min + (rows + 0.5) * self.dy
        return np.column_stack((x, y))

    def connected(self, points: Sequence[Sequence[float]]) -> bool:
        """Whether every point's cell is free and all lie in one connected component.

        The step from a point to its cell centre is not on the grid: it keeps at least
        ``clearance - (cell diagonal - cell size) / 4`` (a few mm) if the point itself has
        the clearance, which :class:`~zcbf_gym.envs.scenario.Scenario` checks.
        """
        labels = {int(self.labels[self.cell_of(p)]) for p in points}
        return len(labels) == 1 and 0 not in labels


def rasterize_obstacle(
    obstacle: Obstacle, mask: np.ndarray, xs: np.ndarray, ys: np.ndarray, pad: float
) -> None:
    """Set ``mask`` where the cell centre is within ``pad`` [m] of the area ``obstacle``
    can ever occupy (:func:`distance_bounds`' lower bound): exactly
    :func:`~zcbf_gym.envs.geometry.swept_shapes`, except for a motion with a looser lower
    bound, such as an :class:`~zcbf_gym.envs.path_motions.Orbit`, whose chord capsules are
    covered by an annulus (a superset).

    Works from the obstacle description instead of pymunk shapes because that is several
    times faster (a box is one separable distance, an orbit one annulus instead of
    ``ORBIT_CHORDS`` capsules); the tests check it against :func:`rasterize_shape`.
    Arguments as for :func:`rasterize_shape`.
    """
    low, high = swept_bounds(obstacle)
    window = _window(xs, ys, (low[0] - pad, low[1] - pad), (high[0] + pad, high[1] + pad))
    if window is not None:
        (r0, r1, c0, c1), x, y = window
        lower, _ = distance_bounds(obstacle, x, y)
        mask[r0:r1, c0:c1] |= lower <= pad


def swept_bounds(obstacle: Obstacle) -> tuple[tuple[float, float], tuple[float, float]]:
    """``((x_min, y_min), (x_max, y_max))`` [m] around the obstacle's swept area: its
    body's bounding box if static, else its motion's
    :meth:`~zcbf_gym.envs.motion_base.Motion.swept_bounds` (for an orbit, around the annulus
    of :func:`distance_bounds`)."""
    motion = obstacle.motion
    if motion is not None:
        return motion.swept_bounds(obstacle)
    px, py = obstacle.position
    hx, hy = body_half_extents(obstacle.shape, obstacle.angle)
    return (px - hx, py - hy), (px + hx, py + hy)


def distance_bounds(
    obstacle: Obstacle, x: np.ndarray, y: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds [m] on the distance from the points ``(x, y)`` (broadcast)
    to the obstacle's swept area, 0 inside: exact (the same array twice) for a static
    obstacle, else its motion's :meth:`~zcbf_gym.envs.motion_base.Motion.distance_bounds`
    (exact for the pieces of its swept area by default; an orbit bounds its chord capsules
    between two annuli about the orbit circle).
    """
    motion = obstacle.motion
    if motion is not None:
        return motion.distance_bounds(obstacle, x, y)
    px, py = obstacle.position
    shape = obstacle.shape
    if isinstance(shape, Circle):
        d = np.maximum(np.hypot(x - px, y - py) - shape.radius, 0.0)
    elif isinstance(shape, Box):
        d = box_distance(x - px, y - py, obstacle.angle, 0.5 * shape.width, 0.5 * shape.height)
    else:
        d = polygon_distance(x, y, world_vertices(obstacle))
    return d, d


def _window(
    xs: np.ndarray, ys: np.ndarray, low: Sequence[float], high: Sequence[float]
) -> tuple[tuple[int, int, int, int], np.ndarray, np.ndarray] | None:
    """Index range and centre coordinates of the cells whose centre lies in a box."""
    c0, c1 = np.searchsorted(xs, (low[0], high[0]))
    r0, r1 = np.searchsorted(ys, (low[1], high[1]))
    if c0 >= c1 or r0 >= r1:
        return None
    return (int(r0), int(r1), int(c0), int(c1)), xs[None, c0:c1], ys[r0:r1, None]


def rasterize_shape(
    shape: pymunk.Shape, mask: np.ndarray, xs: np.ndarray, ys: np.ndarray, pad: float
) -> None:
    """Set ``mask[row, col]`` where the cell centre ``(xs[col], ys[row])`` is within
    ``pad`` [m] of ``shape`` (exact: a polygon grows rounded corners).

    Args:
        shape: a pymunk Circle, Segment or Poly (its radius counts).
        mask: boolean array ``(len(ys), len(xs))``, updated in place.
        xs: ascending cell-centre x coordinates [m].
        ys: ascending cell-centre y coordinates [m].
        pad: inflation [m], >= 0.
    """
    shape.cache_bb()
    bb = shape.bb
    c0, c1 = np.searchsorted(xs, (bb.left - pad, bb.right + pad))
    r0, r1 = np.searchsorted(ys, (bb.bottom - pad, bb.top + pad))
    if c0 >= c1 or r0 >= r1:
        return
    x = xs[c0:c1][None, :]
    y = ys[r0:r1][:, None]
    body = shape.body
    reach = shape.radius + pad
    if isinstance(shape, pymunk.Circle):
        cx, cy = body.local_to_world(shape.offset)
        distance = np.hypot(x - cx, y - cy)
    elif isinstance(shape, pymunk.Segment):
        distance = segment_distance(
            x, y, body.local_to_world(shape.a), body.local_to_world(shape.b)
        )
    elif isinstance(shape, pymunk.Poly):
        vertices = np.array([tuple(body.local_to_world(v)) for v in shape.get_vertices()])
        distance = polygon_distance(x, y, vertices)
    else:
        raise TypeError(f"cannot rasterize a {type(shape).__name__}")
    mask[r0:r1, c0:c1] |= distance <= reach
