"""The numpy reference ray cast: the beam geometry both backends share, and the cast."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zcbf_gym.common import ROBOT_PRESETS
from zcbf_gym.envs.lidar import LidarConfig
from zcbf_gym.envs.lidar_reference import ReferenceCast, beam_terms
from zcbf_gym.envs.scenario import Arena, Box, Obstacle, Scenario
from zcbf_gym.envs.world import World


def world(obstacles: tuple = ()) -> World:
    scenario = Scenario(Arena(0.0, -2.0, 10.0, 2.0), obstacles, (1.0, 0.0, 0.0), ((8.0, 0.0),))
    return World(scenario, ROBOT_PRESETS["turtlebot3_burger"], np.random.default_rng(0))


def test_beam_terms_hold_each_beam_direction_and_the_index_period() -> None:
    config = LidarConfig(num_beams=8)
    terms, period = beam_terms(config)
    angles = config.angle_increment * np.arange(8)
    np.testing.assert_allclose(terms[:, 1], np.cos(angles))  # dx
    np.testing.assert_allclose(terms[:, 2], np.sin(angles))  # dy
    np.testing.assert_array_equal(terms[:, 0], -terms[:, 2])
    np.testing.assert_array_equal(terms[:, 3], -terms[:, 1])
    assert period == 8.0
    partial = LidarConfig(num_beams=181, fov=math.pi)  # 1 deg apart: 360 beams a turn
    assert beam_terms(partial)[1] == pytest.approx(360.0)


def test_cast_reaches_the_walls_of_an_empty_arena() -> None:
    config = LidarConfig(num_beams=4, backend="numpy", range_max=10.0)
    ranges = np.empty(4)
    ReferenceCast(config, world()).cast(np.array([1.0, 0.0, 0.0]), ranges)
    np.testing.assert_allclose(ranges, [9.0, 2.0, 1.0, 2.0])  # +x, +y, -x, -y


def test_cast_from_inside_a_box_reads_zero_on_every_beam() -> None:
    config = LidarConfig(num_beams=16, backend="numpy")
    ranges = np.full(16, 5.0)
    box = (Obstacle(Box(1.0, 1.0), (5.0, 0.0)),)
    ReferenceCast(config, world(box)).cast(np.array([5.1, 0.2, 0.3]), ranges)
    np.testing.assert_array_equal(ranges, 0.0)
