"""The robot's sensors in one episode: the LiDAR and the odometry, advanced together.

:class:`EpisodeSensors` builds both for a new :class:`~zcbf_gym.envs.world.World` and
brings them up to date after every world step, in the order a real robot's drivers
would: the LiDAR records the motion (for the skew of a sweeping scan) and takes its next
scan, then the odometry integrates the step. It is apart from
:class:`~zcbf_gym.envs.navigation.NavigationEnv` because it owns the random streams of
the sensors: the LiDAR's generator, and the odometry's, spawned from the LiDAR's so that
turning drift on leaves the scans (and the env's later resets) as they were without it.
"""

from __future__ import annotations

import numpy as np

from zcbf_gym.common import LaserScan
from zcbf_gym.envs.lidar import LidarConfig, make_lidar
from zcbf_gym.envs.odometry import Odometry, OdometryConfig
from zcbf_gym.envs.world import World


class EpisodeSensors:
    """The LiDAR and the odometry of one episode, with their random generators.

    Args:
        lidar: the LiDAR's beam layout and sensor model.
        odometry: the odometry model (``exact`` reports the true pose).
        world: the world the sensors observe, at the episode's start.
        rng: the LiDAR's generator; the odometry's is its first child.

    Attributes:
        scan: the latest scan (frozen), taken at construction and after every
            :meth:`update`.
        odometry: the drifting odometry, ``None`` when exact.
    """

    def __init__(
        self,
        lidar: LidarConfig,
        odometry: OdometryConfig,
        world: World,
        rng: np.random.Generator,
    ) -> None:
        self._world = world
        self._lidar = make_lidar(lidar, world)
        self._rng = rng
        self._sweeping = lidar.time_increment > 0.0
        self.odometry: Odometry | None = None
        if not odometry.exact:
            odometry_rng = rng.spawn(1)[0]
            start = (*world.robot_pose[:2], world.robot_heading_unwrapped)
            self.odometry = Odometry(odometry, np.array(start), odometry_rng)
        self.scan: LaserScan = self._lidar.scan(rng)

    def update(self, u: np.ndarray) -> None:
        """The world just stepped under the input ``u = (v, w)``: take the next scan and
        integrate the odometry."""
        world = self._world
        if self._sweeping:
            self._lidar.record_motion(u)
        self.scan = self._lidar.scan(self._rng)
        if self.odometry is not None:
            self.odometry.update(world.robot_pose, world.robot_heading_unwrapped)

    @property
    def pose_estimate(self) -> np.ndarray:
        """The robot pose ``(x [m], y [m], theta [rad])`` from odometry, a fresh array."""
        return self._world.robot_pose if self.odometry is None else self.odometry.pose

    def sensor_pose(self) -> np.ndarray:
        """The laser's true world pose now (the robot's with the mount composed)."""
        return self._lidar.sensor_pose()
