"""Tests for zcbf_gym.envs.geometry: shapes, swept regions, overlap and clearance."""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pytest

from zcbf_gym.envs.geometry import (
    ORBIT_CHORDS,
    body_vertices,
    bounding_radius,
    obstacle_shapes,
    point_clearance,
    shapes_overlap,
    swept_shapes,
    world_vertices,
)
from zcbf_gym.envs.scenario import (
    Bounce,
    Box,
    Circle,
    Obstacle,
    Orbit,
    Polygon,
    RandomWalk,
    Waypoints,
)


def static_body() -> pymunk.Body:
    return pymunk.Body(body_type=pymunk.Body.STATIC)


def box_signed_distance(point: np.ndarray, center, angle: float, width, height) -> float:
    """Independent signed distance to a rotated rectangle (Inigo Quilez's box SDF)."""
    c, s = math.cos(angle), math.sin(angle)
    d = np.asarray(point, dtype=float) - np.asarray(center, dtype=float)
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
    q = np.abs(local) - np.array([width / 2, height / 2])
    return float(np.linalg.norm(np.maximum(q, 0.0)) + min(max(q[0], q[1]), 0.0))


def test_body_vertices_box_is_ccw_and_centred() -> None:
    v = body_vertices(Box(2.0, 1.0))
    assert v is not None
    np.testing.assert_array_equal(v, [[-1, -0.5], [1, -0.5], [1, 0.5], [-1, 0.5]])
    assert body_vertices(Circle(0.3)) is None


def test_body_vertices_polygon_as_given() -> None:
    ccw = ((0.0, -1.0), (1.0, 0.0), (0.0, 1.0), (-1.0, 0.0))
    np.testing.assert_array_equal(body_vertices(Polygon(ccw)), ccw)


def test_bounding_radius_analytic() -> None:
    assert bounding_radius(Circle(0.4)) == 0.4
    assert bounding_radius(Box(0.6, 0.8)) == pytest.approx(0.5)
    assert bounding_radius(Polygon(((0, 0), (2, 0), (0, 1)))) == pytest.approx(2.0)


def test_body_vertices_rejects_unknown_shape() -> None:
    with pytest.raises(TypeError, match="shape"):
        body_vertices("square")  # type: ignore[arg-type]


def test_obstacle_shapes_place_body_and_match_analytic_distance() -> None:
    rng = np.random.default_rng(0)
    obstacle = Obstacle(Box(1.2, 0.4), position=(1.0, -2.0), angle=0.7)
    body = static_body()
    shapes = obstacle_shapes(obstacle, body)
    assert isinstance(shapes[0], pymunk.Poly)
    assert tuple(body.position) == (1.0, -2.0)
    assert body.angle == 0.7
    for point in rng.uniform(-3, 3, size=(200, 2)) + np.array([1.0, -2.0]):
        expected = box_signed_distance(point, (1.0, -2.0), 0.7, 1.2, 0.4)
        assert point_clearance(shapes, point) == pytest.approx(expected, abs=1e-12)


def test_world_vertices_match_pymunk_poly() -> None:
    obstacle = Obstacle(Polygon(((0, 0), (1, 0), (0.2, 0.9))), position=(3.0, 1.0), angle=-1.1)
    shape = obstacle_shapes(obstacle, static_body())[0]
    assert isinstance(shape, pymunk.Poly)
    from_pymunk = {
        (round(p.x, 12), round(p.y, 12))
        for p in (shape.body.local_to_world(v) for v in shape.get_vertices())
    }
    ours = {(round(x, 12), round(y, 12)) for x, y in world_vertices(obstacle)}
    assert ours == from_pymunk


def test_circle_clearance_exact() -> None:
    shapes = obstacle_shapes(Obstacle(Circle(0.5), position=(2.0, 0.0)), static_body())
    assert point_clearance(shapes, (0.0, 0.0)) == pytest.approx(1.5, abs=1e-15)
    assert point_clearance(shapes, (2.1, 0.0)) == pytest.approx(-0.4, abs=1e-15)
    assert point_clearance([], (0.0, 0.0)) == math.inf


def test_shapes_overlap_respects_gap() -> None:
    a = obstacle_shapes(Obstacle(Circle(0.5), position=(0.0, 0.0)), static_body())
    b = obstacle_shapes(Obstacle(Box(1.0, 1.0), position=(1.5, 0.0)), static_body())
    # Gap between them is exactly 0.5 m.
    assert not shapes_overlap(a, b)
    assert not shapes_overlap(a, b, gap=0.49)
    assert shapes_overlap(a, b, gap=0.51)
    assert shapes_overlap(b, a, gap=0.51)
    c = obstacle_shapes(Obstacle(Circle(0.2), position=(1.4, 0.1)), static_body())
    assert shapes_overlap(b, c)  # containment counts
    with pytest.raises(ValueError, match="gap"):
        shapes_overlap(a, b, gap=-0.1)


def test_shapes_overlap_agrees_with_box_sdf() -> None:
    rng = np.random.default_rng(1)
    box = obstacle_shapes(Obstacle(Box(1.0, 0.5), position=(0.0, 0.0), angle=0.3), static_body())
    for centre in rng.uniform(-1.5, 1.5, size=(300, 2)):
        disc = obstacle_shapes(Obstacle(Circle(0.2), position=tuple(centre)), static_body())
        distance = box_signed_distance(centre, (0, 0), 0.3, 1.0, 0.5) - 0.2
        if abs(distance) < 1e-9:
            continue
        assert shapes_overlap(box, disc) == (distance < 0), centre
        if abs(distance - 0.1) > 1e-9:
            assert shapes_overlap(disc, box, gap=0.1) == (distance < 0.1), centre


def test_swept_static_is_own_shape() -> None:
    obstacle = Obstacle(Circle(0.3), position=(1.0, 1.0))
    shapes = swept_shapes(obstacle, static_body())
    assert point_clearance(shapes, (1.0, 2.0)) == pytest.approx(0.7)


def test_swept_region_for_bounce_and_random_walk() -> None:
    region = (0.0, 0.0, 4.0, 2.0)
    for motion in (Bounce((0.3, 0.1), region), RandomWalk(0.3, region)):
        shapes = swept_shapes(Obstacle(Circle(0.2), (1.0, 1.0), motion=motion), static_body())
        assert point_clearance(shapes, (2.0, 1.0)) == pytest.approx(-1.0)
        assert point_clearance(shapes, (5.0, 1.0)) == pytest.approx(1.0)


def test_swept_waypoint_capsules() -> None:
    obstacle = Obstacle(Box(0.6, 0.8), (0.0, 0.0), motion=Waypoints(((2.0, 0.0), (2.0, 2.0)), 0.5))
    shapes = swept_shapes(obstacle, static_body())
    assert len(shapes) == 2
    # Capsule radius = bounding radius 0.5 about the polyline.
    assert point_clearance(shapes, (1.0, 1.0)) == pytest.approx(0.5)
    assert point_clearance(shapes, (1.0, -0.5)) == pytest.approx(0.0, abs=1e-12)
    assert point_clearance(shapes, (3.0, 2.0)) == pytest.approx(1.0 - 0.5)


def test_swept_shapes_expressed_in_given_body_frame() -> None:
    obstacle = Obstacle(Circle(0.3), position=(1.0, 1.0), motion=Orbit((0.0, 1.0), 1.0))
    body = static_body()
    body.position = (5.0, -3.0)
    body.angle = 1.0
    moved = swept_shapes(obstacle, body)
    plain = swept_shapes(obstacle, static_body())
    for point in [(0.0, 0.0), (1.0, 1.0), (-1.2, 1.0), (0.3, 2.4)]:
        assert point_clearance(moved, point) == pytest.approx(point_clearance(plain, point))


def test_swept_orbit_covers_every_body_position() -> None:
    rng = np.random.default_rng(2)
    center, start = np.array([1.0, -1.0]), np.array([2.5, -0.2])
    obstacle = Obstacle(Box(0.4, 0.2), tuple(start), angle=0.5, motion=Orbit(tuple(center), 0.8))
    shapes = swept_shapes(obstacle, static_body())
    assert len(shapes) == ORBIT_CHORDS
    radius = np.linalg.norm(start - center)
    phase0 = math.atan2(*(start - center)[::-1])
    corners = world_vertices(obstacle) - start
    for phase in rng.uniform(0, 2 * math.pi, 300):
        centre = center + radius * np.array([math.cos(phase0 + phase), math.sin(phase0 + phase)])
        for corner in corners:
            assert point_clearance(shapes, centre + corner) <= 1e-12
    # The ring is not a disc: the orbit centre stays free.
    assert point_clearance(shapes, tuple(center)) > 0.5


def test_shapes_keep_their_temporary_body_alive() -> None:
    import gc

    shapes = obstacle_shapes(Obstacle(Circle(0.5), position=(2.0, 0.0)), static_body())
    swept = swept_shapes(Obstacle(Box(1.0, 1.0), position=(-2.0, 0.0)), static_body())
    gc.collect()
    assert shapes[0].body is not None and swept[0].body is not None
    assert point_clearance(shapes, (0.0, 0.0)) == pytest.approx(1.5)
    assert not shapes_overlap(shapes, swept, gap=2.9)
    assert shapes_overlap(shapes, swept, gap=3.1)
