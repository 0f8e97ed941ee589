"""Tests for zcbf_gym.envs.lidar_kernels: the compiled ray cast against analytic scans.

The agreement with the numpy reference and with pymunk on random worlds is tested through
:class:`~zcbf_gym.envs.lidar.Lidar` in ``test_lidar.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from zcbf_gym.common import RobotSpec
from zcbf_gym.envs.lidar_kernels import cast_rays, sensor_inside
from zcbf_gym.envs.scenario import Arena, Box, Circle, Obstacle, Scenario
from zcbf_gym.envs.world import World

TINY = RobotSpec("tiny", radius=0.01, v_max=1.0, w_max=1.0)


def world_with(obstacles) -> World:
    scenario = Scenario(
        Arena(0.0, 0.0, 4.0, 4.0),
        tuple(obstacles),
        (0.5, 0.5, 0.0),
        ((3.7, 0.5),),
        robot_radius=TINY.radius,
        clearance_margin=0.0,
    )
    return World(scenario, TINY, np.random.default_rng(0))


def cast(world: World, x: float, y: float, heading: float, beams: int) -> np.ndarray:
    t = world.shape_tables
    angles = 2 * math.pi / beams * np.arange(beams)
    ranges = np.empty(beams)
    cast_rays(
        x, y, heading, world.centre_table, t.seg_start, t.seg_end, t.seg_normal,
        t.seg_owner, t.circle_owner, t.circle_radius, np.cos(angles), np.sin(angles),
        2 * math.pi / beams, float(beams), 0.0, 10.0, ranges,
    )  # fmt: skip
    return ranges


def test_walls_and_circle_are_hit_where_geometry_says() -> None:
    world = world_with([Obstacle(Circle(0.5), (3.0, 2.0))])
    ranges = cast(world, 1.0, 2.0, 0.0, 4)  # beams east, north, west, south
    np.testing.assert_allclose(ranges, [1.5, 2.0, 1.0, 2.0], atol=1e-12)


def test_sensor_inside_polygons_and_circles_but_not_walls() -> None:
    world = world_with([Obstacle(Box(1.0, 1.0), (2.0, 2.0)), Obstacle(Circle(0.3), (3.0, 3.0))])
    t = world.shape_tables
    args = (t.seg_start, t.seg_normal, t.seg_owner, t.poly_bounds, t.circle_owner)

    def inside(x: float, y: float) -> bool:
        return sensor_inside(x, y, world.centre_table, *args, t.circle_radius)

    assert inside(2.2, 2.3) and inside(3.1, 3.0) and inside(2.5, 2.0)  # on an edge counts
    assert not inside(1.0, 1.0) and not inside(2.6, 2.0) and not inside(3.31, 3.0)


@pytest.mark.parametrize("heading", [0.0, 1.0, -2.5])
def test_turning_the_sensor_rotates_the_scan(heading: float) -> None:
    world = world_with([Obstacle(Box(0.4, 1.2), (3.0, 1.0), angle=0.4)])
    beams = 360
    base = cast(world, 1.5, 2.0, heading, beams)
    shift = 37
    turned = cast(world, 1.5, 2.0, heading + shift * 2 * math.pi / beams, beams)
    np.testing.assert_allclose(turned, np.roll(base, -shift), atol=1e-9)
    assert np.isfinite(base).all()
