"""The area a moving obstacle can sweep, as pymunk-free pieces, and planar distances.

A motion describes everywhere its obstacle can ever be as a union of :class:`Capsule`,
:class:`Rectangle` and :class:`ConvexPolygon` pieces in world coordinates [m]
(:meth:`zcbf_gym.envs.motion_base.Motion.swept_area`). The pymunk geometry
(:func:`zcbf_gym.envs.geometry.swept_shapes`) turns them into pymunk shapes for the overlap
and clearance checks; the free-space grid (:mod:`zcbf_gym.envs.free_space`) rasterizes them
with the vectorized distances here (points are given as 2-D arrays ``x``, ``y`` that
broadcast together, e.g. a row of cell-centre x and a column of y). Keeping them free of
pymunk lets the scenario value types (and a motion plugin) describe sweeps without
importing the physics engine.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

Vec2 = tuple[float, float]
Bounds = tuple[Vec2, Vec2]
"""``((x_min, y_min), (x_max, y_max))`` [m]."""


@dataclass(frozen=True)
class Capsule:
    """Every point within ``radius`` [m] of the segment ``a -> b`` (a disc when ``a == b``)."""

    a: Vec2
    b: Vec2
    radius: float

    def bounds(self) -> Bounds:
        (ax, ay), (bx, by), r = self.a, self.b, self.radius
        return (min(ax, bx) - r, min(ay, by) - r), (max(ax, bx) + r, max(ay, by) + r)

    def distance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Distance [m] from the points ``(x, y)`` (broadcast) to the capsule, 0 inside."""
        return np.maximum(segment_distance(x, y, self.a, self.b) - self.radius, 0.0)


@dataclass(frozen=True)
class Rectangle:
    """The axis-aligned rectangle ``(x_min, y_min, x_max, y_max)`` [m]."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float

    def bounds(self) -> Bounds:
        return (self.x_min, self.y_min), (self.x_max, self.y_max)

    def corners(self) -> list[Vec2]:
        """Counter-clockwise from ``(x_min, y_min)``."""
        x0, y0, x1, y1 = self.x_min, self.y_min, self.x_max, self.y_max
        return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]

    def distance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        x0, y0, x1, y1 = self.x_min, self.y_min, self.x_max, self.y_max
        cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        return box_distance(x - cx, y - cy, 0.0, 0.5 * (x1 - x0), 0.5 * (y1 - y0))


@dataclass(frozen=True)
class ConvexPolygon:
    """A convex polygon with counter-clockwise world ``vertices`` [m] (at least 3)."""

    vertices: tuple[Vec2, ...]

    def bounds(self) -> Bounds:
        xs, ys = zip(*self.vertices, strict=True)
        return (min(xs), min(ys)), (max(xs), max(ys))

    def distance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return polygon_distance(x, y, np.asarray(self.vertices, dtype=np.float64))


Piece = Capsule | Rectangle | ConvexPolygon


def union_bounds(pieces: Sequence[Piece]) -> Bounds:
    """Bounding box of the union of ``pieces`` (at least one)."""
    boxes = [piece.bounds() for piece in pieces]
    return (
        (min(b[0][0] for b in boxes), min(b[0][1] for b in boxes)),
        (max(b[1][0] for b in boxes), max(b[1][1] for b in boxes)),
    )


def union_distance(pieces: Sequence[Piece], x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Exact distance [m] from the points ``(x, y)`` (broadcast) to the union, 0 inside."""
    if len(pieces) == 1:
        return pieces[0].distance(x, y)
    return np.min([piece.distance(x, y) for piece in pieces], axis=0)


# ---------------------------------------------------------------- planar distances
def box_distance(
    x: np.ndarray, y: np.ndarray, angle: float, half_width: float, half_height: float
) -> np.ndarray:
    """Distance to a centred rectangle turned by ``angle`` (0 inside): separable."""
    if angle != 0.0:
        c, s = math.cos(angle), math.sin(angle)
        x, y = c * x + s * y, c * y - s * x
    du = np.maximum(np.abs(x) - half_width, 0.0)
    dv = np.maximum(np.abs(y) - half_height, 0.0)
    return np.sqrt(du * du + dv * dv)


def segment_distance(
    x: np.ndarray, y: np.ndarray, a: Sequence[float], b: Sequence[float]
) -> np.ndarray:
    """Distance from the points ``(x, y)`` (broadcast) to the segment ``a -> b``."""
    ex, ey = b[0] - a[0], b[1] - a[1]
    px, py = x - a[0], y - a[1]
    length2 = ex * ex + ey * ey
    if length2 == 0.0:
        return np.hypot(px, py)
    t = np.clip((px * ex + py * ey) * (1.0 / length2), 0.0, 1.0)
    return np.hypot(px - t * ex, py - t * ey)


def polygon_distance(x: np.ndarray, y: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Distance to a convex polygon (0 inside), vectorized over its edges."""
    a = vertices[:, :, None, None]
    e = (np.roll(vertices, -1, axis=0) - vertices)[:, :, None, None]
    px, py = x[None] - a[:, 0], y[None] - a[:, 1]
    ex, ey = e[:, 0], e[:, 1]
    cross = ex * py - ey * px
    area2 = float(np.sum(vertices[:, 0] * e[:, 1, 0, 0] - vertices[:, 1] * e[:, 0, 0, 0]))
    inside = np.all(cross >= 0.0, axis=0) if area2 > 0.0 else np.all(cross <= 0.0, axis=0)
    t = np.clip((px * ex + py * ey) / (ex * ex + ey * ey), 0.0, 1.0)
    edge = np.min(np.hypot(px - t * ex, py - t * ey), axis=0)
    return np.where(inside, 0.0, edge)
