"""The true state of a navigation world, for evaluation only.

:func:`ground_truth` is what :meth:`~zcbf_gym.envs.navigation.NavigationEnv.ground_truth`
returns: obstacle poses, velocities and outlines that no sensor of the robot reports.
It is a module of its own so that what may be used to *score* the safety filter, but
never to feed it, is in one place, apart from what the robot perceives
(:mod:`~zcbf_gym.envs.sensors`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from zcbf_gym.envs.world import World


def ground_truth(world: World, robot_input: np.ndarray) -> dict[str, Any]:
    """True robot and obstacle states of ``world`` now, fresh arrays.

    Keys: ``robot_pose`` (3,), ``robot_input`` (2,) [m/s, rad/s] (a copy of
    ``robot_input``, the last executed input), ``obstacle_positions`` (n, 2),
    ``obstacle_angles`` (n,), ``obstacle_velocities`` (n, 2), ``obstacle_is_moving``
    (n,), ``obstacle_bounding_radii`` (n,), ``obstacle_outlines`` (a list of ``(k, 2)``
    polygons or ``(cx, cy, r)`` circles [m]), ``min_clearance`` [m], ``in_collision``,
    ``time`` [s].
    """
    truth: dict[str, Any] = {
        "robot_pose": world.robot_pose,
        "robot_input": robot_input.copy(),
    }
    for name, value in world.obstacle_states().items():
        truth[f"obstacle_{name}"] = np.array(value, copy=True)
    truth["obstacle_outlines"] = world.obstacle_outlines()
    truth["min_clearance"] = float(world.min_clearance())
    truth["in_collision"] = bool(world.in_collision())
    truth["time"] = float(world.time)
    return truth
