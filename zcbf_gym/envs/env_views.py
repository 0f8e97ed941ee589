"""Read-only views of a :class:`~zcbf_gym.envs.navigation.NavigationEnv`.

:class:`NavigationViews`, a base class of the env, is what wrappers, the safety filter
and the evaluation read from ``env.unwrapped`` between steps: the scan and the odometry
pose a real robot has, the goals, the settings, and the evaluation-only ground truth. It
is apart from :mod:`~zcbf_gym.envs.navigation` so that module reads as the Gymnasium env
(spaces, reset, step, render, close); the views change nothing, and read the episode
state that ``NavigationEnv.reset`` sets (the attributes declared below).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from zcbf_gym.common import LaserScan, ObservationLayout, RobotSpec
from zcbf_gym.envs.env_config import RewardConfig
from zcbf_gym.envs.goal_progress import GoalProgress
from zcbf_gym.envs.ground_truth import ground_truth
from zcbf_gym.envs.lidar import LidarConfig
from zcbf_gym.envs.odometry import OdometryConfig
from zcbf_gym.envs.scenario import Scenario
from zcbf_gym.envs.sensors import EpisodeSensors
from zcbf_gym.envs.world import World


class NavigationViews:
    """The env's read-only state; every episode value raises :class:`RuntimeError`
    before the first ``reset()``."""

    # Set by NavigationEnv.__init__:
    _robot: RobotSpec
    _lidar_config: LidarConfig
    _odometry_config: OdometryConfig
    _reward: RewardConfig
    _control_period: float
    _goal_tolerance: float
    _layout: ObservationLayout
    _world: World | None
    # Set by NavigationEnv.reset:
    _scenario: Scenario
    _sensors: EpisodeSensors
    _progress: GoalProgress
    _last_input: np.ndarray

    def _require_world(self, what: str) -> World:
        if self._world is None:
            raise RuntimeError(f"NavigationEnv.{what} is available after reset()")
        return self._world

    @property
    def scan(self) -> LaserScan:
        """The latest LiDAR scan (a frozen value, safe to keep)."""
        self._require_world("scan")
        return self._sensors.scan

    @property
    def scan_stamp(self) -> float:
        """Simulated time [s] of the latest scan's first beam, its ROS header stamp: the
        last beam is taken now, beam ``i`` at ``scan_stamp + i * scan.time_increment``."""
        world = self._require_world("scan_stamp")
        scan = self._sensors.scan
        return float(world.time) - (scan.num_beams - 1) * scan.time_increment

    @property
    def odometry_pose(self) -> np.ndarray:
        """Robot pose ``(x [m], y [m], theta [rad])`` from odometry, a fresh array: the
        true pose with exact odometry (the default), else the drifting estimate of
        :class:`~zcbf_gym.envs.odometry.Odometry`."""
        self._require_world("odometry_pose")
        return self._sensors.pose_estimate

    @property
    def odometry_config(self) -> OdometryConfig:
        return self._odometry_config

    @property
    def robot(self) -> RobotSpec:
        return self._robot

    @property
    def control_period(self) -> float:
        """Time each action is held [s]."""
        return self._control_period

    @property
    def observation_layout(self) -> ObservationLayout:
        return self._layout

    @property
    def lidar_config(self) -> LidarConfig:
        return self._lidar_config

    @property
    def reward_config(self) -> RewardConfig:
        return self._reward

    @property
    def goal_tolerance(self) -> float:
        """Goal radius [m]."""
        return self._goal_tolerance

    @property
    def scenario(self) -> Scenario:
        """The scenario of the current episode."""
        self._require_world("scenario")
        return self._scenario

    @property
    def goals(self) -> np.ndarray:
        """Goal positions ``(n_goals, 2)`` [m], a fresh array."""
        self._require_world("goals")
        return self._progress.goals.copy()

    @property
    def goal_index(self) -> int:
        """Index of the current goal, which is also the number reached so far."""
        self._require_world("goal_index")
        return self._progress.index

    @property
    def current_goal(self) -> np.ndarray:
        """The goal being pursued ``(x, y)`` [m] (the last one once all are reached)."""
        self._require_world("current_goal")
        return self._progress.current.copy()

    @property
    def sim_time(self) -> float:
        """Simulated time since reset [s]."""
        return float(self._require_world("sim_time").time)

    def ground_truth(self) -> dict[str, Any]:
        """True robot and obstacle states, fresh arrays: FOR EVALUATION ONLY.

        The safety filter must work from the scan and odometry alone; use this to score
        it, never to feed it. The keys are those of
        :func:`zcbf_gym.envs.ground_truth.ground_truth`.
        """
        return ground_truth(self._require_world("ground_truth"), self._last_input)
