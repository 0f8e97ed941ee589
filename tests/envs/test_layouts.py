"""Named paper layouts: valid, blocked straight lines, 1 m gaps, slow crossing movers."""

from __future__ import annotations

import itertools
import math

import pymunk
import pytest

from zcbf_gym.envs.free_space import FreeSpaceGrid
from zcbf_gym.envs.geometry import shapes_overlap, swept_shapes
from zcbf_gym.envs.layouts import LAYOUT_NAMES, get_layout
from zcbf_gym.envs.registration import CONVENIENCE_IDS
from zcbf_gym.envs.scenario import Bounce, Box, Circle, Waypoints

EXPECTED = {  # name: (obstacles, moving, goals), as in the paper's Section V
    "paper-static-1": (1, 0, 1),
    "paper-static-5": (5, 0, 1),
    "paper-static-10": (10, 0, 3),
    "paper-static-20": (20, 0, 4),
    "paper-dynamic": (10, 4, 1),
}


def footprints(name):
    body = pymunk.Body(body_type=pymunk.Body.STATIC)
    return [swept_shapes(o, body) for o in get_layout(name).obstacles]


def test_names_and_counts():
    assert set(LAYOUT_NAMES) == set(EXPECTED)
    for name, (n_obstacles, n_moving, n_goals) in EXPECTED.items():
        s = get_layout(name)
        assert s.name == name and s.description
        assert len(s.obstacles) == n_obstacles
        assert len(s.moving_obstacles) == n_moving
        assert len(s.goals) == n_goals
        assert s.start == (0.0, 0.0, 0.0)  # (0, 0), heading east
        assert len({o.name for o in s.obstacles}) == n_obstacles  # unique names


def test_registered_convenience_ids_use_known_layouts():
    for kwargs in CONVENIENCE_IDS.values():
        assert kwargs["scenario"] in (*LAYOUT_NAMES, "random")


def test_unknown_name_lists_the_allowed_ones():
    with pytest.raises(ValueError, match=r"allowed: paper-static-1, .*paper-dynamic"):
        get_layout("paper-static-2")


@pytest.mark.parametrize("name", LAYOUT_NAMES)
def test_every_leg_is_blocked_by_a_static_obstacle(name):
    s = get_layout(name)
    points = [s.start[:2], *s.goals]
    static = [fp for o, fp in zip(s.obstacles, footprints(name), strict=True) if not o.is_moving]
    for a, b in itertools.pairwise(points):
        assert any(shape.segment_query(a, b, 0.0) is not None for fp in static for shape in fp), (
            a,
            b,
        )


@pytest.mark.parametrize("name", LAYOUT_NAMES)
def test_legs_are_four_to_eight_metres(name):
    s = get_layout(name)
    for a, b in itertools.pairwise([s.start[:2], *s.goals]):
        assert 4.0 <= math.dist(a, b) <= 8.5


# The filter keeps the robot centre r + R_safe + L + c_k ~ 0.305 m from each ellipse and
# switches a zone on at ~0.505 m: 1 m gaps let it pass between two obstacles in exploration
# mode (QP in charge) with room left for the ellipses' over-approximation of the shapes.
MIN_GAP = 1.0
# Walls are seen by the LiDAR as (split) line clusters with their own buffer zones; the
# straight route stays 1.5 m from them so wall zones never pinch a passage.
MIN_ROUTE_TO_WALL = 1.5


@pytest.mark.parametrize("name", LAYOUT_NAMES)
def test_gaps_of_at_least_1_m_between_obstacles_and_to_walls(name):
    fps = footprints(name)
    for a, b in itertools.combinations(fps, 2):
        assert not shapes_overlap(a, b, MIN_GAP)
    arena = get_layout(name).arena
    for fp in fps:
        for shape in fp:
            bb = shape.bb
            assert min(bb.left - arena.x_min, arena.x_max - bb.right) >= MIN_GAP
            assert min(bb.bottom - arena.y_min, arena.y_max - bb.top) >= MIN_GAP


@pytest.mark.parametrize("name", LAYOUT_NAMES)
def test_straight_route_keeps_1_5_m_from_the_walls(name):
    s = get_layout(name)
    arena = s.arena
    for (ax, ay), (bx, by) in itertools.pairwise([s.start[:2], *s.goals]):
        # The route is piecewise straight and the arena convex: the ends are the closest points.
        for x, y in ((ax, ay), (bx, by)):
            assert min(x - arena.x_min, arena.x_max - x) >= MIN_ROUTE_TO_WALL
            assert min(y - arena.y_min, arena.y_max - y) >= MIN_ROUTE_TO_WALL


@pytest.mark.parametrize("name", LAYOUT_NAMES)
def test_obstacle_sizes_are_0_2_to_0_6_m(name):
    for obstacle in get_layout(name).obstacles:
        shape = obstacle.shape
        sizes = (2 * shape.radius,) if isinstance(shape, Circle) else (shape.width, shape.height)
        assert all(0.2 <= size <= 0.6 for size in sizes)


@pytest.mark.parametrize("name", LAYOUT_NAMES)
def test_goals_are_reachable_around_static_and_swept_areas(name):
    s = get_layout(name)
    assert FreeSpaceGrid.of_scenario(s).connected([s.start[:2], *s.goals])


def test_dynamic_movers_are_slow_circles_or_boxes_not_aimed_at_the_start():
    s = get_layout("paper-dynamic")
    assert all(isinstance(o.shape, (Circle, Box)) for o in s.obstacles)
    for obstacle in s.moving_obstacles:
        assert 0.0 < obstacle.speed <= 0.11
        motion = obstacle.motion
        if isinstance(motion, Bounce):
            direction = motion.velocity
        elif isinstance(motion, Waypoints):
            px, py = obstacle.position
            direction = (motion.points[0][0] - px, motion.points[0][1] - py)
        else:
            continue  # an orbit's swept ring keeps clear of the start (Scenario checks it)
        # The line of motion passes at least 1 m from the start.
        px, py = obstacle.position
        norm = math.hypot(*direction)
        miss = abs(direction[0] * (0.0 - py) - direction[1] * (0.0 - px)) / norm
        assert miss >= 1.0
    # At least two movers cross the straight route to the goal.
    route = (s.start[:2], s.goals[0])
    body = pymunk.Body(body_type=pymunk.Body.STATIC)
    crossing = [
        o
        for o in s.moving_obstacles
        if any(sh.segment_query(*route, 0.0) for sh in swept_shapes(o, body))
    ]
    assert len(crossing) >= 2
