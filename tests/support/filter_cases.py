"""A scenario in which every filter method's backup engages, and episode recordings.

Shared by the filter's reproducibility tests (tests/control/test_filter_reset.py) and the
wrapper's (tests/wrappers/test_safety_filter_reset.py); :data:`DISC_AHEAD` by the wrapper's
and the barrier plugin's tests.
"""

from __future__ import annotations

import copy
from typing import NamedTuple

import gymnasium as gym
import numpy as np

import zcbf_gym
from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.envs.scenario import Arena, Box, Circle, Obstacle, Scenario, Waypoints
from zcbf_gym.wrappers import SafetyFilterWrapper

gym.register_envs(zcbf_gym)

# A wall between start and goal (cbf-zone gets stuck; its backup engages after ~3 s) and a
# disc shuttling behind it (a dynamic track with a Kalman filter).
WALL_AHEAD = Scenario(
    arena=Arena(-2.0, -3.0, 5.0, 3.0),
    obstacles=(
        Obstacle(Box(0.3, 1.2), (0.9, 0.0)),
        Obstacle(Circle(0.2), (2.2, 1.2), motion=Waypoints(((2.2, -1.2),), 0.1)),
    ),
    start=(0.0, 0.0, 0.0),
    goals=((3.0, 0.0),),
    name="wall-ahead",
)


# One disc straight ahead of the start: driving full speed ahead must be filtered. The
# walls stay beyond the LiDAR's 3.5 m range so that only the disc is perceived.
DISC_AHEAD = Scenario(
    arena=Arena(-4.0, -4.0, 9.0, 4.0),
    obstacles=(Obstacle(Circle(0.3), (1.5, 0.0)),),
    start=(0.0, 0.0, 0.0),
    goals=((5.0, 0.0),),
    name="disc-ahead",
)


class FilterInput(NamedTuple):
    """One ``SafetyFilter.filter`` call's arguments."""

    u_nom: np.ndarray
    scan: LaserScan
    pose: np.ndarray
    time: float
    goal: np.ndarray


def make_wrapped(method: str) -> SafetyFilterWrapper:
    env = gym.make("zcbf_gym/Navigation-v0", scenario=WALL_AHEAD)
    return SafetyFilterWrapper(env, method=method)


def toward_goal(env: gym.Env) -> np.ndarray:
    """Normalized action: full speed, turning toward the goal (it runs into the wall)."""
    base = env.unwrapped
    x, y, theta = base.odometry_pose
    gx, gy = base.current_goal
    bearing = np.arctan2(gy - y, gx - x) - theta
    return np.array([1.0, np.clip(2.0 * np.arctan2(np.sin(bearing), np.cos(bearing)), -1, 1)])


def record_inputs(seed: int, steps: int) -> list[FilterInput]:
    """The filter inputs of a closed-loop ``cbf-zone`` episode, to replay open loop."""
    env = make_wrapped("cbf-zone")
    env.reset(seed=seed)
    base, robot = env.unwrapped, env.unwrapped.robot
    inputs = []
    for _ in range(steps):
        action = toward_goal(env)
        u_nom, scan = robot.action_to_input(action), copy.deepcopy(base.scan)
        pose, goal = base.odometry_pose.copy(), np.array(base.current_goal)
        inputs.append(FilterInput(u_nom, scan, pose, float(base.sim_time), goal))
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    return inputs
