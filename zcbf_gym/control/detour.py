"""Detour waypoints: where the backup MPC should head when the robot is stuck.

Beyond the paper. Its backup (Algorithm 2) is an MPC with the goal-seeking cost. With a
short horizon (2 s, 0.44 m of travel for a TurtleBot3) that cost has a local minimum in
front of any obstacle that blocks the straight line to the goal: every sidestep the horizon
can see first INCREASES the distance to the goal, so the optimizer keeps the robot where the
one-step QP left it (measured: the robot stood in front of a box on the route for 170 s).
The remedy is the classic one of local planners (tangent bug, VFH): look for the
free direction closest to the goal and give the MPC a waypoint along it. The MPC still
enforces the D-CBF constraints on the way; the waypoint only removes the local minimum.

:class:`DetourPlanner` fans ``n_directions`` rays of length ``reach`` around the robot and
keeps those whose points all stay in every obstacle's safe set (``h >= margin``, or not
lower than the current value while the robot is still inside a margin), ``h`` the
configured barrier's numpy form (:mod:`barriers`). For the built-in barriers the rays are
tested only against the tracks that can reach them: one farther than ``reach + margin``
beyond its circumscribed circle has ``h > margin`` at every ray point (the answer is the
same, at a fraction of the cost among ~20 tracks). Among them it picks
the cheapest by

    cost = ||w - goal|| + heading_weight * reach * (1 - cos(angle to the heading))
           + switch_weight * ||w - previous waypoint||

The first term is progress (the tangent-bug choice); the second, small, breaks the tie
between two symmetric detours toward the side the unicycle already faces; the third keeps
the side once chosen so the robot does not dither between them.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from zcbf_gym.control.barriers import Barrier, exact_barrier, radial_barrier, resolve_barrier
from zcbf_gym.control.zones import TIME_SLACK, StuckDetector

# Barriers never below the distance to the ellipse's circumscribed circle minus the
# clearance (the polar radius, and the distance to the boundary, never exceed the major
# semi-axis): the planner skips the tracks that cannot reach a ray under that bound.
_CIRCLE_BOUNDED_FORMS = (radial_barrier, exact_barrier)


class DetourChoice(NamedTuple):
    """The planner's answer.

    Attributes:
        waypoint: ``(x, y)`` [m], or None when every ray is blocked.
        direct: the ray straight at the goal is free (the way is open again).
    """

    waypoint: np.ndarray | None
    direct: bool


class DetourPlanner:
    """Pick a short-range waypoint in free space toward the goal.

    Args:
        reach: ray length [m] (> 0); the waypoint's distance from the robot.
        n_directions: rays in the fan (>= 4), evenly spaced, the first straight at the goal.
        samples: points tested per ray (>= 2), evenly spaced, the last at the waypoint.
        heading_weight: weight of the turning tie-breaker (>= 0), see module docstring.
        switch_weight: weight of the hysteresis term (>= 0), see module docstring.
        barrier: the barrier that decides which points are free: a registered name
            (``FilterConfig.distance_model``) or a :class:`~zcbf_gym.control.barriers.Barrier`.
    """

    def __init__(
        self,
        reach: float = 1.0,
        n_directions: int = 36,
        samples: int = 10,
        heading_weight: float = 0.05,
        switch_weight: float = 0.5,
        barrier: str | Barrier = "radial",
    ) -> None:
        self.reach = float(reach)
        self.barrier = resolve_barrier(barrier)
        self.n_directions, self.samples = int(n_directions), int(samples)
        self.heading_weight, self.switch_weight = float(heading_weight), float(switch_weight)
        self._offsets = np.linspace(0.0, 2.0 * np.pi, self.n_directions, endpoint=False)
        self._fractions = np.linspace(1.0 / self.samples, 1.0, self.samples)
        self._previous: np.ndarray | None = None

    @property
    def previous(self) -> np.ndarray | None:
        """The last waypoint returned (None after :meth:`reset` or when none was found)."""
        return None if self._previous is None else self._previous.copy()

    def reset(self) -> None:
        """Forget the chosen side (call when the backup is released)."""
        self._previous = None

    def plan(
        self,
        pose: np.ndarray,
        goal: np.ndarray,
        ellipses: np.ndarray,
        clearance: float,
        margin: float,
    ) -> DetourChoice:
        """The waypoint ``(x, y)`` [m] and whether the straight way to the goal is free.

        The waypoint is None when every ray is blocked. A goal closer than ``reach`` with a
        free straight line is returned as it is.

        Args:
            pose: robot pose ``(x, y, theta)`` [m, m, rad].
            goal: goal ``(x, y)`` [m].
            ellipses: obstacle ellipses ``(n, 5)``.
            clearance: robot radius + R_safe [m] (the barrier's clearance).
            margin: required barrier value along the ray [m] (the buffer margin ``c_k``).
        """
        position = np.asarray(pose[:2], dtype=np.float64)
        goal = np.asarray(goal, dtype=np.float64)
        to_goal = goal - position
        goal_distance = float(np.hypot(*to_goal))
        angles = np.arctan2(to_goal[1], to_goal[0]) + self._offsets
        directions = np.column_stack((np.cos(angles), np.sin(angles)))
        length = min(self.reach, goal_distance) if goal_distance > 1e-9 else self.reach
        points = position + length * self._fractions[None, :, None] * directions[:, None, :]
        if len(ellipses):
            ellipses = np.asarray(ellipses, dtype=np.float64).reshape(-1, 5)
            now = self.barrier.values_at(position, ellipses, clearance)
            floor = np.minimum(now, margin) - 1e-6  # inside a margin: do not get closer
            near = self._may_block(position, ellipses, clearance + length, margin)
            h = self.barrier.values_at(points.reshape(-1, 1, 2), ellipses[near][None], clearance)
            free = np.all((h >= floor[near]).reshape(self.n_directions, self.samples, -1),
                          axis=(1, 2))  # fmt: skip
        else:
            free = np.ones(self.n_directions, dtype=bool)
        if not free.any():
            self._previous = None
            return DetourChoice(None, False)
        ends = points[:, -1]
        turn = 1.0 - np.cos(angles - float(pose[2]))
        cost = np.hypot(*(ends - goal).T) + self.heading_weight * self.reach * turn
        if self._previous is not None:
            cost = cost + self.switch_weight * np.hypot(*(ends - self._previous).T)
        cost[~free] = np.inf
        index = int(np.argmin(cost))
        self._previous = ends[index].copy()
        return DetourChoice(ends[index].copy(), bool(free[0]))

    def _may_block(
        self, position: np.ndarray, ellipses: np.ndarray, reach: float, margin: float
    ) -> np.ndarray:
        """Mask of the tracks whose ``h`` may fall to ``margin`` within ``reach`` [m] (the
        ray length plus the clearance) of ``position``: all of them for a barrier without
        the circle bound (``_CIRCLE_BOUNDED_FORMS``)."""
        if self.barrier.numpy not in _CIRCLE_BOUNDED_FORMS:
            return np.ones(len(ellipses), dtype=bool)
        centre_distance = np.hypot(ellipses[:, 0] - position[0], ellipses[:, 1] - position[1])
        return centre_distance - np.maximum(ellipses[:, 2], ellipses[:, 3]) - reach <= margin


def detour_target(
    planner: DetourPlanner,
    stuck: StuckDetector,
    pose: np.ndarray,
    goal: np.ndarray,
    ellipses: np.ndarray,
    clearance: float,
    margin: float,
    time: float,
    min_time: float,
) -> np.ndarray | None:
    """Where the stuck robot's backup MPC heads: a free waypoint of ``planner``.

    Returns None, releasing ``stuck`` (the backup), once the straight way to the goal is
    free again and the backup has acted for ``min_time`` [s]: the robot has got past what
    blocked it and the QP can take over (the tangent-bug leave rule). Every ray blocked:
    the goal itself (the MPC's own cost then decides). ``time`` [s] is the filter's.
    """
    choice = planner.plan(pose, goal, ellipses, clearance, margin)
    engaged_since = stuck.engaged_since
    held = time - (time if engaged_since is None else engaged_since)
    if choice.direct and held >= min_time - TIME_SLACK:
        stuck.release()
        planner.reset()
        return None
    return goal if choice.waypoint is None else choice.waypoint
