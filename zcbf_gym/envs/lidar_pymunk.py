"""The LiDAR from pymunk: one ``Space.segment_query_first`` per beam.

The test oracle of :class:`zcbf_gym.envs.lidar.Lidar` and the benchmarks' baseline
(``scripts/benchmark_lidar.py``); :mod:`zcbf_gym.envs.lidar` re-exports it.
"""

from __future__ import annotations

import numpy as np

from zcbf_gym.common import LaserScan
from zcbf_gym.envs.lidar_model import LidarConfig, ScanOutput
from zcbf_gym.envs.world import OBSTACLE_FILTER, World


class PymunkLidar:
    """The same scan as :class:`Lidar` from one pymunk ``segment_query_first`` per beam.

    Slow (a Python loop over beams); use it as a reference and benchmark baseline.

    Args:
        config: beam layout and sensor model.
        world: the world to observe.
    """

    def __init__(self, config: LidarConfig, world: World) -> None:
        if not isinstance(config, LidarConfig):
            raise TypeError(
                f"PymunkLidar.config must be a LidarConfig, got {type(config).__name__}"
            )
        self.config = config
        self.world = world
        self._output = ScanOutput(config, world)
        self._ranges = np.empty(config.num_beams)

    def sensor_pose(self) -> np.ndarray:
        """The laser's world pose now (the robot's true pose with the mount composed)."""
        return self._output.sensor_pose()

    def record_motion(self, u: np.ndarray) -> None:
        """Nothing to record: this LiDAR takes every beam at the same instant."""

    def scan(self, rng: np.random.Generator | None = None) -> LaserScan:
        """One sweep at the world's current state (see :meth:`Lidar.scan`), from the
        mounted pose; no scan skew (``LidarConfig`` rejects ``time_increment`` here)."""
        x, y, theta = self._output.sensor_pose().tolist()
        dx, dy = self._output.beam_directions(theta)
        reach = self.config.range_max
        query = self.world.space.segment_query_first
        ranges = self._ranges
        ranges.fill(np.inf)
        for i, (ux, uy) in enumerate(zip(dx.tolist(), dy.tolist(), strict=True)):
            hit = query((x, y), (x + reach * ux, y + reach * uy), 0.0, OBSTACLE_FILTER)
            if hit is not None:
                ranges[i] = hit.alpha * reach
        return self._output.finish(ranges, rng)
