"""ground_truth: the world's true state, in fresh arrays."""

from __future__ import annotations

import numpy as np

from zcbf_gym.common import ROBOT_PRESETS
from zcbf_gym.envs.ground_truth import ground_truth
from zcbf_gym.envs.scenario import Arena, Bounce, Circle, Obstacle, Scenario
from zcbf_gym.envs.world import World


def world() -> World:
    scenario = Scenario(
        arena=Arena(0.0, -2.0, 10.0, 2.0),
        obstacles=(Obstacle(Circle(0.3), (5.0, 0.0), motion=Bounce((0.5, 0.0), (3, -1, 8, 1))),),
        start=(1.0, 0.0, 0.0),
        goals=((9.5, 1.5),),
    )
    return World(scenario, ROBOT_PRESETS["turtlebot3_burger"], np.random.default_rng(0))


def test_reports_the_true_state_in_fresh_arrays() -> None:
    w = world()
    robot_input = np.array([0.2, 0.1])
    truth = ground_truth(w, robot_input)
    assert list(truth) == [
        "robot_pose", "robot_input", "obstacle_positions", "obstacle_angles",
        "obstacle_velocities", "obstacle_is_moving", "obstacle_bounding_radii",
        "obstacle_outlines", "min_clearance", "in_collision", "time",
    ]  # fmt: skip
    np.testing.assert_array_equal(truth["obstacle_positions"], [[5.0, 0.0]])
    np.testing.assert_array_equal(truth["obstacle_velocities"], [[0.5, 0.0]])
    assert truth["min_clearance"] == w.min_clearance() and not truth["in_collision"]
    truth["robot_input"][0] = 9.0
    truth["obstacle_positions"][0, 0] = 9.0
    assert robot_input[0] == 0.2 and w.obstacle_positions[0, 0] == 5.0
