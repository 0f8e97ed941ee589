"""Tests for zcbf_gym.envs.contact_kernels: clearance against pymunk, continuous contact."""

from __future__ import annotations

import numpy as np
import pytest
from support.world_cases import grid_scenario

from zcbf_gym.common import ROBOT_PRESETS
from zcbf_gym.envs.contact_kernels import first_contact, signed_clearance
from zcbf_gym.envs.world import OBSTACLE_FILTER, World

BURGER = ROBOT_PRESETS["turtlebot3_burger"]


def tables(world: World) -> tuple[np.ndarray, ...]:
    t = world.shape_tables
    return (
        t.seg_start,
        t.seg_end,
        t.seg_normal,
        t.seg_owner,
        t.poly_bounds,
        t.circle_owner,
        t.circle_radius,
    )


@pytest.mark.parametrize("seed", range(4))
def test_signed_clearance_equals_pymunk_nearest_point_query(seed: int) -> None:
    # Points anywhere, inside obstacles too: pymunk reports minus the depth there.
    world = World(grid_scenario(seed, moving=6), BURGER, np.random.default_rng(seed))
    for _ in range(5):
        world.step(np.zeros(2))  # obstacles move
    arena = world.scenario.arena
    rng = np.random.default_rng(seed)
    points = rng.uniform((arena.x_min, arena.y_min), (arena.x_max, arena.y_max), (300, 2))
    inside = 0
    for x, y in points.tolist():
        ours = signed_clearance(x, y, world.centre_table, *tables(world))
        hit = world.space.point_query_nearest((x, y), 1e3, OBSTACLE_FILTER)
        assert ours == pytest.approx(hit.distance, abs=1e-12)
        inside += ours < 0.0
    assert inside > 0  # the comparison covered the negative branch


def test_first_contact_reports_none_when_nothing_is_near() -> None:
    world = World(grid_scenario(0), BURGER, np.random.default_rng(0))
    poses = np.tile(world.robot_pose, (5, 1))
    out = np.empty(4)
    moving = np.zeros(0, dtype=np.intp)
    path = np.zeros((5, 0, 2))
    centres = np.array(world.centre_table)
    radius = BURGER.radius
    found = first_contact(
        poses, 0.0, 0.0, 0.025, moving, path, centres, radius, 0.25 * radius,
        *tables(world), out,
    )  # fmt: skip
    assert found == -1
    assert out[3] == pytest.approx(world.min_clearance(), abs=1e-12)
    np.testing.assert_array_equal(out[:3], poses[-1])
