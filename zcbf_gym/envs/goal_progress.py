"""The score of a navigation episode: goals in order, the reward, the end and the info dict.

:class:`GoalProgress` holds what :class:`~zcbf_gym.envs.navigation.NavigationEnv`'s
docstring states in its Reward, Episode End and Info sections. It is apart from the env so
that the rules turning a step's outcome (a pose, a collision) into a reward, a termination
and ``info`` are in one place, with no simulation or sensor in sight, and the env's
``step`` reads as the order of events.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from zcbf_gym.envs.env_config import RewardConfig


class GoalProgress:
    """The goals of one episode, visited in order, and the score of every step.

    Args:
        goals: goal positions, ``n`` pairs ``(x, y)`` [m] in the order to visit them.
        tolerance: goal radius [m]: a goal is reached when the robot centre is this close.
        reward: weights of the reward terms.
        pose: the robot's true start pose ``(x [m], y [m], theta [rad])``.

    Attributes:
        goals: the goals ``(n, 2)`` [m], read-only.
        index: index of the current goal, which is also the number reached so far.
        collided: whether the robot has collided in this episode.
    """

    def __init__(
        self, goals: Any, tolerance: float, reward: RewardConfig, pose: np.ndarray
    ) -> None:
        goals = np.array(goals, dtype=np.float64).reshape(-1, 2)
        goals.flags.writeable = False
        self.goals = goals
        self.index = 0
        self.collided = False
        self._tolerance = tolerance
        self._reward = reward
        self._distance = self._goal_distance(pose)

    @property
    def current(self) -> np.ndarray:
        """The goal being pursued ``(x, y)`` [m] (the last one once all are reached), a
        read-only view."""
        return self.goals[min(self.index, len(self.goals) - 1)]

    @property
    def all_reached(self) -> bool:
        return self.index >= len(self.goals)

    def score(self, pose: np.ndarray, collision: bool) -> tuple[float, bool, bool]:
        """Score the step that ended at the true ``pose``: ``(reward, goal_reached,
        terminated)``, advancing to the next goal when this one is reached (never on a
        collision step)."""
        weights = self._reward
        distance = self._goal_distance(pose)
        reward = weights.progress_weight * (self._distance - distance) - weights.time_cost
        goal_reached = not collision and not self.all_reached and distance <= self._tolerance
        if goal_reached:
            reward += weights.goal_bonus
            self.index += 1
            distance = self._goal_distance(pose)
        if collision:
            reward -= weights.collision_penalty
            self.collided = True
        self._distance = distance
        return float(reward), bool(goal_reached), bool(collision or self.all_reached)

    def info(
        self, collision: bool, goal_reached: bool, min_clearance: float, time: float
    ) -> dict[str, Any]:
        """The step's ``info`` dict (fresh scalars; keys in the env docstring's Info)."""
        return {
            "cost": 1.0 if collision else 0.0,
            "collision": bool(collision),
            "goal_reached": bool(goal_reached),
            "is_success": bool(self.all_reached and not self.collided),
            "goal_index": int(self.index),
            "min_clearance": float(min_clearance),
            "time": float(time),
        }

    def _goal_distance(self, pose: np.ndarray) -> float:
        """Distance [m] from the robot centre to the current goal."""
        gx, gy = self.current.tolist()
        x, y, _ = pose.tolist()
        return math.hypot(gx - x, gy - y)
