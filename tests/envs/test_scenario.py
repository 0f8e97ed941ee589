"""Scenario value types: conversion, parameter checks and whole-scenario geometry checks."""

from __future__ import annotations

import itertools
import math
import subprocess
import sys

import numpy as np
import pymunk
import pytest

from zcbf_gym.envs.geometry import shapes_overlap, swept_shapes
from zcbf_gym.envs.scenario import (
    MAX_OBSTACLE_SPEED,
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
    body_half_extents,
)

ARENA = Arena(-5.0, -5.0, 5.0, 5.0)


def scenario(obstacles=(), start=(0.0, 0.0, 0.0), goals=((4.0, 0.0),), **kwargs) -> Scenario:
    return Scenario(ARENA, obstacles, start, goals, **kwargs)


def circle(x, y, r=0.3, name="", motion=None) -> Obstacle:
    return Obstacle(Circle(r), (x, y), motion=motion, name=name)


# ---------------------------------------------------------------- conversion
def test_lists_become_tuples_and_scenario_is_hashable():
    poly = Polygon([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    obstacle = Obstacle(poly, [2.0, 2.0], motion=None)
    s = Scenario(ARENA, [obstacle], [0, 0, 0], [[4, 0], [-4, 0]])
    assert s.obstacles == (obstacle,)
    assert s.start == (0.0, 0.0, 0.0) and isinstance(s.start[0], float)
    assert s.goals == ((4.0, 0.0), (-4.0, 0.0))
    assert poly.vertices == ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0))
    assert hash(s) == hash(Scenario(ARENA, [obstacle], (0, 0, 0), ((4, 0), (-4, 0))))
    assert s.description == "" and s.clearance == pytest.approx(0.155)


def test_numpy_scalars_accepted_and_bools_rejected():
    assert Circle(np.float32(0.25)).radius == pytest.approx(0.25)
    with pytest.raises(TypeError, match=r"Circle.radius"):
        Circle(True)
    with pytest.raises(TypeError, match="position"):
        Obstacle(Circle(0.2), "ab")


def test_description_is_ignored_by_equality():
    assert scenario(description="a") == scenario(description="b")
    assert scenario(name="a") != scenario(name="b")


def test_static_and_moving_views_and_speed():
    moving = circle(2.0, 0.0, 0.2, motion=Orbit((2.0, -1.0), -0.1))
    s = scenario([circle(-2.0, 2.0), moving], goals=((4.0, 3.0),))
    assert s.static_obstacles == (s.obstacles[0],)
    assert s.moving_obstacles == (moving,)
    assert moving.speed == pytest.approx(0.1)  # |w| * R = 0.1 * 1.0
    assert s.obstacles[0].speed == 0.0


# ---------------------------------------------------------------- shapes and motions
@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: Circle(0.0), "Circle.radius must be a real number > 0"),
        (lambda: Circle(-1.0), "Circle.radius must be a real number > 0"),
        (lambda: Circle(math.inf), "Circle.radius must be finite"),
        (lambda: Box(0.5, 0.0), "Box.height must be a real number > 0"),
        (lambda: Box(-0.5, 1.0), "Box.width must be a real number > 0"),
        (lambda: Polygon([(0, 0), (1, 0)]), "at least 3"),
        (lambda: Polygon([(0, 0), (0, 1), (1, 0)]), "clockwise"),
        (lambda: Polygon([(0, 0), (2, 0), (1, 0.2), (2, 2), (0, 2)]), "clockwise"),
        (lambda: Polygon([(0, 0), (1, 0), (1, 0), (0, 1)]), "straight or repeats"),
        (lambda: Polygon([(0, 0), (1, 0), (2, 0), (0, 1)]), "straight or repeats"),
        (lambda: Bounce((0.0, 0.0), (0, 0, 1, 1)), "Bounce.velocity must be non-zero"),
        (lambda: Bounce((0.1, 0.0), (0, 0, 0, 1)), "Bounce.region"),
        (lambda: Waypoints([], 0.1), "at least 1"),
        (lambda: Waypoints([(1, 1)], 0.0), "Waypoints.speed must be > 0"),
        (lambda: Orbit((0, 0), 0.0), "Orbit.angular_speed must be non-zero"),
        (lambda: RandomWalk(-0.1, (0, 0, 1, 1)), "RandomWalk.speed must be > 0"),
        (lambda: RandomWalk(0.1, (0, 0, 1, 1), -1.0), "heading_noise must be >= 0"),
        (lambda: RandomWalk(0.1, (1, 0, 0, 1)), "RandomWalk.region"),
    ],
)
def test_bad_parameters_name_the_field(build, message):
    with pytest.raises(ValueError, match=message):
        build()


def test_pentagram_is_rejected_although_every_turn_is_left():
    star = [(math.cos(a), math.sin(a)) for a in np.arange(5) * 4 * math.pi / 5]
    with pytest.raises(ValueError, match="more than once"):
        Polygon(star)


def test_convex_counter_clockwise_polygon_is_accepted():
    hexagon = [(math.cos(a), math.sin(a)) for a in np.arange(6) * math.pi / 3]
    assert len(Polygon(hexagon).vertices) == 6


@pytest.mark.parametrize(
    ("obstacle_kwargs", "message"),
    [
        # 0.6 m wide body in a 0.5 m wide region.
        (
            dict(
                shape=Box(0.6, 0.2), position=(0, 0), motion=Bounce((0.1, 0), (-0.25, -1, 0.25, 1))
            ),
            "does not fit",
        ),
        # Region exactly as wide as the body: no room to move.
        (
            dict(shape=Circle(0.2), position=(0, 0), motion=Bounce((0.1, 0), (-0.2, -1, 0.2, 1))),
            "does not fit",
        ),
        (
            dict(shape=Circle(0.2), position=(0.9, 0), motion=RandomWalk(0.1, (-1, -1, 1, 1))),
            "not inside",
        ),
        (
            dict(shape=Circle(0.2), position=(1, 1), motion=Waypoints([(1, 1), (1.0, 1.0)], 0.1)),
            "zero length",
        ),
        (
            dict(shape=Circle(0.2), position=(1, 1), motion=Orbit((1, 1), 0.1)),
            "Orbit radius is zero",
        ),
    ],
)
def test_body_must_fit_its_motion(obstacle_kwargs, message):
    with pytest.raises(ValueError, match=message):
        Obstacle(name="mover", **obstacle_kwargs)


def test_rotated_box_fit_uses_its_rotated_extent():
    # A 0.6 x 0.2 box turned 90 degrees is 0.2 wide: it fits a 0.5 m wide region.
    Obstacle(Box(0.6, 0.2), (0, 0), math.pi / 2, Bounce((0.1, 0), (-0.25, -1, 0.25, 1)))


@pytest.mark.parametrize("seed", range(20))
def test_body_half_extents_match_pymunk_bounding_box(seed):
    rng = np.random.default_rng(seed)
    angle = float(rng.uniform(-math.pi, math.pi))
    shapes = [
        Circle(float(rng.uniform(0.1, 1.0))),
        Box(float(rng.uniform(0.1, 1.0)), float(rng.uniform(0.1, 1.0))),
        Polygon([(0.5, -0.2), (0.9, 0.4), (0.1, 0.6)]),  # origin outside: asymmetric
    ]
    body = pymunk.Body(body_type=pymunk.Body.STATIC)
    for shape in shapes:
        hx, hy = body_half_extents(shape, angle)
        bb = swept_shapes(Obstacle(shape, (0.0, 0.0), angle), body)[0].bb
        assert hx == pytest.approx(max(-bb.left, bb.right), abs=1e-9)
        assert hy == pytest.approx(max(-bb.bottom, bb.top), abs=1e-9)


# ---------------------------------------------------------------- scenario geometry
def test_overlapping_static_obstacles_are_named():
    obstacles = [circle(-3, 3, name="a"), circle(0, 3, name="b"), circle(-2.6, 3.1, name="crate")]
    with pytest.raises(
        ValueError, match=r"obstacles\[0\] \(name 'a'\) overlaps obstacles\[2\] \(name 'crate'\)"
    ):
        scenario(obstacles)


def test_unnamed_obstacles_are_named_by_index():
    with pytest.raises(ValueError, match=r"^obstacles\[0\] overlaps obstacles\[1\]$"):
        scenario([circle(-3, 3), circle(-2.5, 3)])


def test_static_obstacle_inside_a_bounce_region_overlaps_its_swept_area():
    mover = Obstacle(
        Circle(0.2), (-3.5, 2.0), motion=Bounce((0.1, 0.0), (-4, 1.5, 0, 2.5)), name="m"
    )
    with pytest.raises(
        ValueError, match=r"obstacles\[0\] \(name 's'\) overlaps obstacles\[1\] \(name 'm'\).*swept"
    ):
        scenario([circle(-1.0, 2.0, 0.2, name="s"), mover])


def test_static_obstacle_on_a_waypoint_path_overlaps():
    mover = Obstacle(Circle(0.2), (-4, -3), motion=Waypoints([(0, -3)], 0.1))
    with pytest.raises(ValueError, match=r"obstacles\[0\] overlaps obstacles\[1\]"):
        scenario([mover, circle(-2.0, -2.7, 0.2)])


def test_moving_obstacles_with_crossing_swept_areas_overlap():
    a = Obstacle(Circle(0.2), (-2, -3), motion=Orbit((-2, -2), 0.1), name="orbit")
    b = Obstacle(Box(0.3, 0.3), (-4, -1), motion=Waypoints([(0, -1)], 0.1), name="line")
    with pytest.raises(
        ValueError, match=r"obstacles\[0\] \(name 'orbit'\) overlaps obstacles\[1\] \(name 'line'\)"
    ):
        scenario([a, b], goals=((4.0, 3.0),))


def test_disjoint_obstacles_close_together_are_valid():
    # 1 cm apart: validation must not demand more than non-overlap.
    s = scenario([circle(-3, 3, 0.3), circle(-2.39, 3, 0.3)])
    assert len(s.obstacles) == 2


def test_region_leaving_the_arena_is_named():
    mover = Obstacle(Circle(0.2), (4.5, 0), motion=Bounce((0.1, 0), (4, -1, 5.5, 1)), name="m")
    with pytest.raises(
        ValueError, match=r"obstacles\[0\] \(name 'm'\): motion region .* leaves the arena"
    ):
        scenario([mover], goals=((0.0, 3.0),))


@pytest.mark.parametrize(
    "obstacle",
    [
        circle(4.9, -3, 0.3),
        Obstacle(Circle(0.2), (3.0, -3.0), motion=Orbit((4.5, -3.0), 0.1)),
        Obstacle(Circle(0.2), (3.0, -3.0), motion=Waypoints([(3.0, -4.9)], 0.1)),
    ],
)
def test_obstacles_and_swept_areas_leaving_the_arena_are_named(obstacle):
    with pytest.raises(ValueError, match=r"obstacles\[0\]: .* leaves the arena"):
        scenario([obstacle], goals=((0.0, 3.0),))


@pytest.mark.parametrize(
    ("start", "goals", "message"),
    [
        (
            (2.0, 2.0, 0.0),
            ((4.0, 0.0),),
            r"start \(2.0, 2.0\) is inside the obstacles\[0\] \(name 'box'\)",
        ),
        (
            (0.0, 0.0, 0.0),
            ((4.0, 0.0), (2.0, 2.5)),
            r"goals\[1\] \(2.0, 2.5\) is 0.100 m from the obstacles\[0\]",
        ),
        ((0.0, 0.0, 0.0), ((6.0, 0.0),), r"goals\[0\] \(6.0, 0.0\) is outside the arena"),
        ((4.9, 0.0, 0.0), ((0.0, 0.0),), r"start \(4.9, 0.0\) is 0.100 m from the arena wall"),
        (
            (0.0, 0.0, 0.0),
            ((-3.0, -3.0),),
            r"goals\[0\] .* inside the swept area of obstacles\[1\]",
        ),
    ],
)
def test_start_and_goal_clearance_errors_name_the_point(start, goals, message):
    box = Obstacle(Box(0.8, 0.8), (2.0, 2.0), name="box")
    walker = Obstacle(Circle(0.2), (-4.0, -3.0), motion=RandomWalk(0.1, (-4.5, -4.5, -2.0, -2.0)))
    with pytest.raises(ValueError, match=message):
        scenario([box, walker], start=start, goals=goals)


def test_clearance_uses_robot_radius_plus_margin():
    # The goal is 0.16 m from the box edge: enough for 0.105 + 0.05, not for a larger robot.
    box = Obstacle(Box(0.8, 0.8), (2.0, 2.0))
    scenario([box], goals=((2.0, 2.56),))
    with pytest.raises(ValueError, match=r"needs >= 0.258"):
        scenario([box], goals=((2.0, 2.56),), robot_radius=0.208)


def test_no_goals_is_rejected():
    with pytest.raises(ValueError, match=r"Scenario.goals needs at least 1"):
        scenario(goals=())


def test_bad_scenario_fields():
    with pytest.raises(TypeError, match=r"Scenario.arena"):
        Scenario((0, 0, 1, 1), (), (0, 0, 0), ((1, 1),))
    with pytest.raises(TypeError, match=r"Scenario.obstacles\[0\]"):
        scenario([Circle(0.2)])
    with pytest.raises(ValueError, match=r"Scenario.start must hold 3"):
        scenario(start=(0, 0))
    with pytest.raises(ValueError, match="robot_radius must be a real number > 0"):
        scenario(robot_radius=0.0)
    with pytest.raises(ValueError, match="Arena must have"):
        Arena(0, 0, 0, 1)


@pytest.mark.parametrize("seed", range(30))
def test_pair_pruning_finds_the_same_overlaps_as_all_pairs(seed):
    """The sort-and-sweep prefilter may skip pairs only when they cannot overlap."""
    rng = np.random.default_rng(seed)
    obstacles = []
    for i in range(12):
        x, y = rng.uniform(-4.0, 4.0, 2)
        if i % 3 == 0:
            obstacles.append(
                Obstacle(Box(*rng.uniform(0.2, 1.2, 2)), (x, y), float(rng.uniform(-3, 3)))
            )
        else:
            obstacles.append(Obstacle(Circle(float(rng.uniform(0.1, 0.7))), (x, y)))
    body = pymunk.Body(body_type=pymunk.Body.STATIC)
    shapes = [swept_shapes(o, body) for o in obstacles]
    expected = any(shapes_overlap(a, b) for a, b in itertools.combinations(shapes, 2))
    arena = Arena(-6, -6, 6, 6)
    try:
        Scenario(arena, obstacles, (-5.5, -5.5, 0), ((5.5, 5.5),))
        found = False
    except ValueError as error:
        assert "overlaps" in str(error)
        found = True
    assert found == expected


def test_importing_the_value_types_does_not_import_pymunk():
    code = "import sys, zcbf_gym.envs.scenario; assert 'pymunk' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


# ---------------------------------------------------------------- speed bounds
@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: Bounce((100.0, 50.0), (-1.0, -1.0, 1.0, 1.0)), r"Bounce.velocity must be at most"),
        (lambda: Waypoints(((1.0, 0.0),), 150.0), r"Waypoints.speed must be at most 5.0 m/s"),
        (lambda: RandomWalk(6.0, (-1.0, -1.0, 1.0, 1.0)), r"RandomWalk.speed must be at most"),
        (
            lambda: Obstacle(Circle(0.1), (2.0, 0.0), motion=Orbit((0.0, 0.0), 10.0)),
            r"motion speed \(\|angular_speed\| \* radius\) must be at most 5.0 m/s .*, got 20.0",
        ),
    ],
)
def test_obstacles_faster_than_a_running_person_are_refused(build, message):
    with pytest.raises(ValueError, match=message):
        build()


def test_the_speed_bound_itself_is_accepted():
    assert MAX_OBSTACLE_SPEED == 5.0
    Waypoints(((1.0, 0.0),), MAX_OBSTACLE_SPEED)
    Obstacle(Circle(0.1), (1.0, 0.0), motion=Orbit((0.0, 0.0), -MAX_OBSTACLE_SPEED))
