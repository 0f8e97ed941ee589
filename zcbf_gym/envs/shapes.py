"""Obstacle shapes in the body frame and their pure-numpy geometry (no pymunk).

:class:`Circle`, :class:`Box` and :class:`Polygon` are frozen values that check their own
parameters; the functions here give their vertices, bounding radius and bounding boxes.
They sit below every other scenario module (the scenario value types, the motions, the
pymunk geometry, the checks), so none of those needs to import another to know a shape.
Re-exported by :mod:`zcbf_gym.envs.scenario`; lengths in metres, angles in radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from zcbf_gym.common.validation import POSITIVE, check_points, check_real

if TYPE_CHECKING:
    from zcbf_gym.envs.scenario import Obstacle

Vec2 = tuple[float, float]
Region = tuple[float, float, float, float]


# ---------------------------------------------------------------- conversion helpers
def _set(obj: object, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


# ---------------------------------------------------------------- shapes (body frame)
@dataclass(frozen=True)
class Circle:
    """A disc of ``radius`` [m] (> 0) centred on the obstacle position."""

    radius: float

    def __post_init__(self) -> None:
        _set(self, "radius", check_real("Circle", "radius", self.radius, **POSITIVE))


@dataclass(frozen=True)
class Box:
    """A rectangle of side lengths ``width`` (body x) and ``height`` (body y) [m], both > 0,
    centred on the obstacle position."""

    width: float
    height: float

    def __post_init__(self) -> None:
        _set(self, "width", check_real("Box", "width", self.width, **POSITIVE))
        _set(self, "height", check_real("Box", "height", self.height, **POSITIVE))


@dataclass(frozen=True)
class Polygon:
    """A convex polygon; ``vertices`` [m] in the body frame, counter-clockwise, >= 3 of
    them, no three consecutive ones collinear (the body origin is the obstacle position)."""

    vertices: tuple[Vec2, ...]

    def __post_init__(self) -> None:
        vertices = check_points("Polygon", "vertices", self.vertices, 3)
        _set(self, "vertices", vertices)
        total_turn = 0.0
        for i in range(len(vertices)):
            (ax, ay), (bx, by), (cx, cy) = (
                vertices[i - 1],
                vertices[i],
                vertices[(i + 1) % len(vertices)],
            )
            cross = (bx - ax) * (cy - by) - (by - ay) * (cx - bx)
            if cross <= 0.0:
                turn = "is straight or repeats a vertex" if cross == 0.0 else "turns clockwise"
                raise ValueError(
                    f"Polygon.vertices must be convex and counter-clockwise; the boundary "
                    f"{turn} at vertex {i} {vertices[i]}"
                )
            total_turn += math.atan2(cross, (bx - ax) * (cx - bx) + (by - ay) * (cy - by))
        # Left turns everywhere can still wind around twice (a pentagram).
        if total_turn > 2.0 * math.pi + 1e-6:
            raise ValueError("Polygon.vertices wind around more than once (not a convex polygon)")


Shape = Circle | Box | Polygon
SHAPE_TYPES: tuple[type, ...] = (Circle, Box, Polygon)


def body_half_extents(shape: Shape, angle: float) -> Vec2:
    """Half width and half height [m] of the axis-aligned box around ``shape`` rotated by
    ``angle`` [rad] (a bounding box, exact for every shape type)."""
    if isinstance(shape, Circle):
        return (shape.radius, shape.radius)
    if isinstance(shape, Box):
        hw, hh = 0.5 * shape.width, 0.5 * shape.height
        c, s = abs(math.cos(angle)), abs(math.sin(angle))
        return (hw * c + hh * s, hw * s + hh * c)
    c, s = math.cos(angle), math.sin(angle)
    xs = [x * c - y * s for x, y in shape.vertices]
    ys = [x * s + y * c for x, y in shape.vertices]
    # The polygon origin need not be its centre: a symmetric bound about the origin.
    return (max(abs(min(xs)), abs(max(xs))), max(abs(min(ys)), abs(max(ys))))


def body_vertices(shape: Shape) -> np.ndarray | None:
    """Counter-clockwise body-frame vertices of a polygonal shape.

    Args:
        shape: a scenario shape.

    Returns:
        ``(k, 2)`` float64 vertices [m] for :class:`Box` (corners, starting bottom-left)
        and :class:`Polygon` (its vertices, reversed if given clockwise), ``None`` for a
        :class:`Circle`.
    """
    if isinstance(shape, Circle):
        return None
    if isinstance(shape, Box):
        hw, hh = 0.5 * float(shape.width), 0.5 * float(shape.height)
        return np.array([[-hw, -hh], [hw, -hh], [hw, hh], [-hw, hh]], dtype=np.float64)
    if isinstance(shape, Polygon):
        return np.asarray(shape.vertices, dtype=np.float64).reshape(-1, 2)
    raise TypeError(f"shape must be Circle, Box or Polygon, got {type(shape).__name__}")


def bounding_radius(shape: Shape) -> float:
    """Circumradius [m] of the shape about the body origin (the obstacle position)."""
    if isinstance(shape, Circle):
        return float(shape.radius)
    vertices = body_vertices(shape)
    assert vertices is not None
    return float(np.max(np.hypot(vertices[:, 0], vertices[:, 1])))


def world_vertices(obstacle: Obstacle, position: Any = None) -> np.ndarray:
    """World-frame vertices ``(k, 2)`` [m] of a polygonal obstacle at ``position``.

    Args:
        obstacle: an obstacle with a :class:`Box` or :class:`Polygon` shape.
        position: centre ``(x, y)`` to place it at [m]; defaults to ``obstacle.position``
            (moving obstacles translate only, so their angle stays ``obstacle.angle``).
    """
    vertices = body_vertices(obstacle.shape)
    if vertices is None:
        raise TypeError("world_vertices needs a Box or Polygon obstacle, got a Circle")
    c, s = math.cos(obstacle.angle), math.sin(obstacle.angle)
    px, py = obstacle.position if position is None else position
    rotated = vertices @ np.array([[c, s], [-s, c]])
    return rotated + np.array([px, py], dtype=np.float64)


def body_extents(obstacle: Obstacle) -> tuple[np.ndarray, np.ndarray]:
    """Exact axis-aligned bounding box of the body relative to its centre: ``(low, high)``,
    each ``(2,)`` [m] (``low <= 0 <= high`` for shapes containing their origin)."""
    if isinstance(obstacle.shape, Circle):
        r = float(obstacle.shape.radius)
        return np.array([-r, -r]), np.array([r, r])
    offsets = world_vertices(obstacle) - np.asarray(obstacle.position, dtype=np.float64)
    return offsets.min(axis=0), offsets.max(axis=0)
