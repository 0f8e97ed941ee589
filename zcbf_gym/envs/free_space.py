"""A conservative occupancy grid of where the robot disc fits, and its connected parts.

Used by the generator to draw starts and goals that are certainly reachable, and by the
tests to check the named layouts the same way. The geometry comes from pymunk shapes
(:mod:`zcbf_gym.envs.geometry`); scipy does the distance transform and the labelling.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pymunk
from scipy import ndimage

from zcbf_gym.envs.geometry import ORBIT_CHORDS, bounding_radius, world_vertices
from zcbf_gym.envs.scenario import (
    Arena,
    Bounce,
    Box,
    Circle,
    Obstacle,
    Orbit,
    RandomWalk,
    Scenario,
    Waypoints,
)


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
                this size).
            shapes: extra pymunk shapes (world frame) counted as occupied.
        """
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
    can ever occupy: exactly :func:`~zcbf_gym.envs.geometry.swept_shapes`, except for an
    :class:`Orbit`, whose chord capsules are covered by an annulus (a superset).

    Works from the obstacle description instead of pymunk shapes because that is several
    times faster (a box is one separable distance, an orbit one annulus instead of
    ``ORBIT_CHORDS`` capsules); the tests check it against :func:`rasterize_shape`.
    Arguments as for :func:`rasterize_shape`.
    """
    motion = obstacle.motion
    px, py = obstacle.position
    if motion is None:
        shape = obstacle.shape
        if isinstance(shape, Circle):
            _fill_box(mask, xs, ys, (px, py), 0.0, (0.0, 0.0), shape.radius + pad)
        elif isinstance(shape, Box):
            half = (0.5 * shape.width, 0.5 * shape.height)
            _fill_box(mask, xs, ys, (px, py), obstacle.angle, half, pad)
        else:
            vertices = world_vertices(obstacle)
            low, high = vertices.min(axis=0) - pad, vertices.max(axis=0) + pad
            window = _window(xs, ys, low, high)
            if window is not None:
                (r0, r1, c0, c1), x, y = window
                mask[r0:r1, c0:c1] |= _polygon_within(x, y, vertices, pad)
    elif isinstance(motion, (Bounce, RandomWalk)):
        x0, y0, x1, y1 = motion.region
        centre = (0.5 * (x0 + x1), 0.5 * (y0 + y1))
        _fill_box(mask, xs, ys, centre, 0.0, (0.5 * (x1 - x0), 0.5 * (y1 - y0)), pad)
    elif isinstance(motion, Waypoints):
        reach = bounding_radius(obstacle.shape) + pad
        path = [obstacle.position, *motion.points]
        for (ax, ay), (bx, by) in itertools.pairwise(path):
            window = _window(
                xs,
                ys,
                (min(ax, bx) - reach, min(ay, by) - reach),
                (max(ax, bx) + reach, max(ay, by) + reach),
            )
            if window is not None:
                (r0, r1, c0, c1), x, y = window
                mask[r0:r1, c0:c1] |= _capsule(x, y, ax, ay, bx, by, reach)
    elif isinstance(motion, Orbit):
        cx, cy = motion.center
        radius = math.hypot(px - cx, py - cy)
        # Chord capsules of radius rho + s (s = sagitta) around chords that stay within
        # s inside the circle: all within rho + 2 s of the circle.
        sagitta = radius * (1.0 - math.cos(math.pi / ORBIT_CHORDS))
        half_width = bounding_radius(obstacle.shape) + 2.0 * sagitta + pad
        outer = radius + half_width
        window = _window(xs, ys, (cx - outer, cy - outer), (cx + outer, cy + outer))
        if window is not None:
            (r0, r1, c0, c1), x, y = window
            distance = np.sqrt((x - cx) ** 2 + (y - cy) ** 2)
            mask[r0:r1, c0:c1] |= np.abs(distance - radius) <= half_width
    else:
        raise TypeError(f"cannot rasterize motion {type(motion).__name__}")


def _window(
    xs: np.ndarray, ys: np.ndarray, low: Sequence[float], high: Sequence[float]
) -> tuple[tuple[int, int, int, int], np.ndarray, np.ndarray] | None:
    """Index range and centre coordinates of the cells whose centre lies in a box."""
    c0, c1 = np.searchsorted(xs, (low[0], high[0]))
    r0, r1 = np.searchsorted(ys, (low[1], high[1]))
    if c0 >= c1 or r0 >= r1:
        return None
    return (int(r0), int(r1), int(c0), int(c1)), xs[None, c0:c1], ys[r0:r1, None]


def _fill_box(
    mask: np.ndarray,
    xs: np.ndarray,
    ys: np.ndarray,
    centre: tuple[float, float],
    angle: float,
    half: tuple[float, float],
    pad: float,
) -> None:
    """Cells within ``pad`` of a rotated rectangle (a disc for ``half = (0, 0)``)."""
    c, s = math.cos(angle), math.sin(angle)
    extent_x = abs(c) * half[0] + abs(s) * half[1] + pad
    extent_y = abs(s) * half[0] + abs(c) * half[1] + pad
    window = _window(
        xs,
        ys,
        (centre[0] - extent_x, centre[1] - extent_y),
        (centre[0] + extent_x, centre[1] + extent_y),
    )
    if window is None:
        return
    (r0, r1, c0, c1), x, y = window
    x = x - centre[0]
    y = y - centre[1]
    if angle == 0.0:
        # Separable: 1-D distances outside the box along each axis.
        du = np.maximum(np.abs(x) - half[0], 0.0)
        dv = np.maximum(np.abs(y) - half[1], 0.0)
    else:
        du = np.maximum(np.abs(c * x + s * y) - half[0], 0.0)
        dv = np.maximum(np.abs(c * y - s * x) - half[1], 0.0)
    mask[r0:r1, c0:c1] |= du * du + dv * dv <= pad * pad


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
        inside = (x - cx) ** 2 + (y - cy) ** 2 <= reach * reach
    elif isinstance(shape, pymunk.Segment):
        a, b = body.local_to_world(shape.a), body.local_to_world(shape.b)
        inside = _capsule(x, y, a[0], a[1], b[0], b[1], reach)
    elif isinstance(shape, pymunk.Poly):
        vertices = np.array([tuple(body.local_to_world(v)) for v in shape.get_vertices()])
        inside = _polygon_within(x, y, vertices, reach)
    else:
        raise TypeError(f"cannot rasterize a {type(shape).__name__}")
    mask[r0:r1, c0:c1] |= inside


def _capsule(
    x: np.ndarray, y: np.ndarray, ax: float, ay: float, bx: float, by: float, reach: float
) -> np.ndarray:
    """Cells within ``reach`` of the segment a-b."""
    ex, ey = bx - ax, by - ay
    length2 = ex * ex + ey * ey
    px, py = x - ax, y - ay
    if length2 == 0.0:
        return px * px + py * py <= reach * reach
    t = np.clip((px * ex + py * ey) * (1.0 / length2), 0.0, 1.0)
    return (px - t * ex) ** 2 + (py - t * ey) ** 2 <= reach * reach


def _polygon_within(x: np.ndarray, y: np.ndarray, vertices: np.ndarray, reach: float) -> np.ndarray:
    """Cells inside a convex polygon (either winding) or within ``reach`` of its boundary.

    Vectorized over the edges (arrays ``(edges, rows, cols)``): a few numpy calls per
    polygon instead of a few per edge.
    """
    a = vertices[:, :, None, None]
    e = (np.roll(vertices, -1, axis=0) - vertices)[:, :, None, None]
    px, py = x[None] - a[:, 0], y[None] - a[:, 1]
    ex, ey = e[:, 0], e[:, 1]
    cross = ex * py - ey * px
    area2 = float(np.sum(vertices[:, 0] * e[:, 1, 0, 0] - vertices[:, 1] * e[:, 0, 0, 0]))
    inside = np.all(cross >= 0.0, axis=0) if area2 > 0.0 else np.all(cross <= 0.0, axis=0)
    if reach <= 0.0:
        return inside
    length2 = ex * ex + ey * ey
    t = np.clip((px * ex + py * ey) / length2, 0.0, 1.0)
    near = np.any((px - t * ex) ** 2 + (py - t * ey) ** 2 <= reach * reach, axis=0)
    return inside | near
