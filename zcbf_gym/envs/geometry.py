"""Obstacle geometry on top of pymunk: shapes, swept regions, overlap and clearance queries.

The world (:mod:`zcbf_gym.envs.world`), the scenario validator and the random generator all
describe obstacles through these functions, so "overlap" and "clearance" mean the same
thing everywhere. The functions build free-standing pymunk shapes (not added to a space);
every query refreshes the shapes' cached world transforms first (``Shape.cache_bb``),
because pymunk only does that itself inside ``Space.step``.

pymunk shapes hold only a weak reference to their body, and a shape whose body has been
garbage-collected crashes the interpreter on the next query. The shapes built here
therefore keep a strong reference to their body (``shape.owner_body``), so
``obstacle_shapes(obstacle, pymunk.Body(body_type=pymunk.Body.STATIC))`` is safe.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import pymunk
from pymunk._chipmunk_cffi import lib as _chipmunk

from zcbf_gym.common.validation import check_real
from zcbf_gym.envs.path_motions import ORBIT_CHORDS
from zcbf_gym.envs.shapes import Circle, body_vertices, bounding_radius, world_vertices
from zcbf_gym.envs.swept_area import Capsule, Piece, Rectangle

if TYPE_CHECKING:
    from zcbf_gym.envs.scenario import Obstacle

__all__ = [
    "ORBIT_CHORDS",
    "body_vertices",
    "bounding_radius",
    "obstacle_shapes",
    "piece_shape",
    "point_clearance",
    "shapes_overlap",
    "swept_shapes",
    "union_bounding_box",
    "world_vertices",
]


def obstacle_shapes(obstacle: Obstacle, body: pymunk.Body) -> list[pymunk.Shape]:
    """The pymunk shapes of an obstacle, attached to ``body``.

    The body is moved to the obstacle's initial pose (``obstacle.position``,
    ``obstacle.angle``) and the shapes are built in its frame, so they move with it.

    Args:
        obstacle: the obstacle to describe.
        body: the pymunk body to attach the shapes to (static or kinematic).

    Returns:
        One :class:`pymunk.Circle` or :class:`pymunk.Poly`, as a list.
    """
    body.position = (float(obstacle.position[0]), float(obstacle.position[1]))
    body.angle = float(obstacle.angle)
    shape = obstacle.shape
    if isinstance(shape, Circle):
        made: pymunk.Shape = pymunk.Circle(body, float(shape.radius))
    else:
        vertices = body_vertices(shape)
        assert vertices is not None
        made = pymunk.Poly(body, [tuple(v) for v in vertices.tolist()])
    _keep_body(made, body)
    made.cache_bb()
    return [made]


def swept_shapes(obstacle: Obstacle, body: pymunk.Body) -> list[pymunk.Shape]:
    """Conservative shapes covering every place the obstacle can ever occupy.

    The shapes are given in world coordinates, expressed in ``body``'s current frame (pass a
    fresh static body to get plain world coordinates); ``body`` is not moved.

    - static obstacle: its own shape at its pose;
    - moving obstacle: the pieces of its motion's
      :meth:`~zcbf_gym.envs.motion_base.Motion.swept_area` (:func:`piece_shape`), e.g.
      the ``region`` rectangle of a :class:`~zcbf_gym.envs.region_motions.Bounce` or
      :class:`~zcbf_gym.envs.region_motions.RandomWalk`, capsules of the shape's bounding
      radius along a :class:`~zcbf_gym.envs.path_motions.Waypoints` polyline, a ring of
      ``ORBIT_CHORDS`` chord capsules for an :class:`~zcbf_gym.envs.path_motions.Orbit`.

    Args:
        obstacle: the obstacle.
        body: the pymunk body the shapes are attached to.
    """
    motion = obstacle.motion
    if motion is None:
        shapes = _static_shapes_on(obstacle, body)
    else:
        shapes = [piece_shape(piece, body) for piece in motion.swept_area(obstacle)]
    for shape in shapes:
        _keep_body(shape, body)
        shape.cache_bb()
    return shapes


def piece_shape(piece: Piece, body: pymunk.Body) -> pymunk.Shape:
    """The pymunk shape of a swept-area piece (world coordinates [m]) in ``body``'s frame:
    a :class:`pymunk.Segment` with radius for a capsule, a :class:`pymunk.Poly` otherwise."""
    if isinstance(piece, Capsule):
        return pymunk.Segment(
            body, _to_local(body, piece.a), _to_local(body, piece.b), piece.radius
        )
    corners = piece.corners() if isinstance(piece, Rectangle) else piece.vertices
    return pymunk.Poly(body, [_to_local(body, p) for p in corners])


def shapes_overlap(a: Sequence[pymunk.Shape], b: Sequence[pymunk.Shape], gap: float = 0.0) -> bool:
    """Whether any shape of ``a`` comes closer than ``gap`` [m] to any shape of ``b``.

    Each shape of ``a`` is inflated by ``gap`` (pymunk's rounded-shape radius: an exact
    Minkowski sum with a disc) and tested with ``Shape.shapes_collide``; containment counts
    as overlap. Shapes that exactly touch (distance == gap) may count either way.

    Args:
        a: first group of shapes.
        b: second group of shapes.
        gap: required clearance [m], >= 0.
    """
    check_real("shapes_overlap", "gap", gap, low=0.0)
    for shape in (*a, *b):
        shape.cache_bb()
    inflated = [_inflate(shape, gap) for shape in a] if gap > 0.0 else list(a)
    for shape_a in inflated:
        bb_a = shape_a.bb
        for shape_b in b:
            if not bb_a.intersects(shape_b.bb):
                continue
            if _contact_count(shape_a, shape_b) > 0:
                return True
    return False


def _contact_count(a: pymunk.Shape, b: pymunk.Shape) -> int:
    # pymunk 7.4's Shape.shapes_collide asserts on a contact-free result (count 0) instead
    # of returning an empty set, so read the count from chipmunk's cpShapesCollide directly.
    return int(_chipmunk.cpShapesCollide(a._shape, b._shape).count)


def point_clearance(shapes: Sequence[pymunk.Shape], point: Sequence[float]) -> float:
    """Signed distance [m] from ``point`` to the union of ``shapes`` (negative inside).

    Exact outside the union; inside, it is minus the depth in the deepest shape (the
    minimum of the shapes' signed distances, from ``Shape.point_query``). ``+inf`` for no
    shapes.
    """
    query = (float(point[0]), float(point[1]))
    best = math.inf
    for shape in shapes:
        shape.cache_bb()
        best = min(best, shape.point_query(query).distance)
    return best


# ---------------------------------------------------------------- helpers
def _keep_body(shape: pymunk.Shape, body: pymunk.Body) -> None:
    # See the module docstring: without this a temporary body frees the shape's C body.
    shape.owner_body = body  # type: ignore[attr-defined]


def _to_local(body: pymunk.Body, point: Sequence[float]) -> tuple[float, float]:
    local = body.world_to_local((float(point[0]), float(point[1])))
    return (float(local[0]), float(local[1]))


def _static_shapes_on(obstacle: Obstacle, body: pymunk.Body) -> list[pymunk.Shape]:
    shape = obstacle.shape
    if isinstance(shape, Circle):
        offset = _to_local(body, obstacle.position)
        return [pymunk.Circle(body, float(shape.radius), offset)]
    vertices = world_vertices(obstacle)
    return [pymunk.Poly(body, [_to_local(body, p) for p in vertices])]


def _inflate(shape: pymunk.Shape, gap: float) -> pymunk.Shape:
    if isinstance(shape, pymunk.Circle):
        inflated: pymunk.Shape = pymunk.Circle(shape.body, shape.radius + gap, shape.offset)
    elif isinstance(shape, pymunk.Segment):
        inflated = pymunk.Segment(shape.body, shape.a, shape.b, shape.radius + gap)
    elif isinstance(shape, pymunk.Poly):
        inflated = pymunk.Poly(shape.body, shape.get_vertices(), radius=shape.radius + gap)
    else:
        raise TypeError(f"cannot inflate a {type(shape).__name__}")
    _keep_body(inflated, shape.body)
    inflated.cache_bb()
    return inflated


def union_bounding_box(shapes: Sequence[pymunk.Shape]) -> tuple[float, float, float, float]:
    """``(x_min, y_min, x_max, y_max)`` [m] of the union of the shapes' bounding boxes."""
    boxes = [shape.bb for shape in shapes]
    return (
        min(b.left for b in boxes),
        min(b.bottom for b in boxes),
        max(b.right for b in boxes),
        max(b.top for b in boxes),
    )
