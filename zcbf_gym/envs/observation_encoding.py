"""The observation vector of the navigation env, encoded fast.

:func:`encode_observation` is :meth:`~zcbf_gym.common.ObservationLayout.encode` of the
env's state with the scan field from a compiled kernel (the numpy version was a sixth of
a step; a test checks both agree). It is apart from
:class:`~zcbf_gym.envs.navigation.NavigationEnv` as the one place where the goal is put
into the robot frame: from the pose estimate, as a real robot sees its goal.
"""

from __future__ import annotations

import math

import numpy as np

from zcbf_gym.common import LaserScan, ObservationLayout
from zcbf_gym.envs.lidar_kernels import encode_scan


def encode_observation(
    layout: ObservationLayout,
    scan: LaserScan,
    goal: np.ndarray,
    pose: np.ndarray,
    last_input: np.ndarray,
) -> np.ndarray:
    """A fresh float32 observation laid out by ``layout``.

    Args:
        layout: the observation's fields and scales.
        scan: the latest LiDAR scan.
        goal: the current goal ``(x, y)`` [m], world frame.
        pose: the robot's pose estimate ``(x [m], y [m], theta [rad])``.
        last_input: the last executed input ``(v [m/s], w [rad/s])``.
    """
    gx, gy = goal.tolist()
    x, y, theta = pose.tolist()
    dx, dy = gx - x, gy - y
    c, s = math.cos(theta), math.sin(theta)
    observation = np.empty(layout.size, dtype=np.float32)
    encode_scan(scan.ranges, scan.range_min, layout.range_max, observation)
    goal_range = layout.goal_range
    v, w = last_input.tolist()
    observation[layout.num_beams :] = (
        min(1.0, max(-1.0, (c * dx + s * dy) / goal_range)),
        min(1.0, max(-1.0, (c * dy - s * dx) / goal_range)),
        min(1.0, max(-1.0, v / layout.v_max)),
        min(1.0, max(-1.0, w / layout.w_max)),
    )
    return observation
