"""encode_observation: the layout's encoding, with the goal seen from the pose estimate."""

from __future__ import annotations

import math

import numpy as np

from zcbf_gym.common import LaserScan, ObservationLayout
from zcbf_gym.envs.observation_encoding import encode_observation

LAYOUT = ObservationLayout(num_beams=6, range_max=3.5, goal_range=10.0, v_max=0.22, w_max=2.84)


def scan() -> LaserScan:
    ranges = np.array([0.5, np.inf, -np.inf, np.nan, 3.5, 0.05])
    return LaserScan(ranges=ranges, angle_min=0.0, angle_increment=math.pi / 3,
                     range_min=0.12, range_max=3.5)  # fmt: skip


def test_equals_the_layout_encoding_with_the_goal_in_the_robot_frame() -> None:
    pose = np.array([1.0, 2.0, math.pi / 2])  # facing +y: a goal at +x is to the right
    goal, last_input = np.array([4.0, 2.0]), np.array([0.1, -3.0])
    observation = encode_observation(LAYOUT, scan(), goal, pose, last_input)
    expected = LAYOUT.encode(scan().ranges, 0.12, np.array([0.0, -3.0]), last_input)
    assert observation.dtype == np.float32
    np.testing.assert_allclose(observation, expected, atol=1e-7)
    assert observation[-1] == -1.0  # w beyond w_max is clipped


def test_every_call_returns_a_fresh_array() -> None:
    args = (LAYOUT, scan(), np.array([4.0, 2.0]), np.zeros(3), np.zeros(2))
    assert encode_observation(*args) is not encode_observation(*args)
