"""A planar 2-D LiDAR: a ray cast over the world (compiled or numpy), and a pymunk reference.

:class:`Lidar` intersects each beam with the walls, polygon edges and circles whose bearings
it can meet (angular culling): by default in the numba kernel of
:mod:`zcbf_gym.envs.lidar_kernels`, or (``backend="numpy"``, the reference) in numpy array
operations (:mod:`zcbf_gym.envs.lidar_reference`).
:class:`PymunkLidar` produces the same scan with one ``Space.segment_query_first`` per
beam; it is the test oracle and the benchmark baseline (``scripts/benchmark_lidar.py``).
The sensor model both share (:class:`LidarConfig`, range limits, noise, dropouts) is in
:mod:`zcbf_gym.envs.lidar_model`.

Beams start at the sensor (the robot centre, or the ``mount`` pose in the robot frame) and
ignore the robot's own disc; with ``time_increment`` > 0 each beam starts from the pose
at its own instant (:mod:`zcbf_gym.envs.lidar_effects`). A sensor inside (or on)
an obstacle reads 0 on every beam, as pymunk's segment query reports such a hit at 0.
Readings follow ROS ``sensor_msgs/LaserScan``: ``+inf`` when nothing is hit within
``range_max``, ``-inf`` when the hit is closer than ``range_min``, ``NaN`` for a dropout.
"""

from __future__ import annotations

import numpy as np

from zcbf_gym.common import LaserScan
from zcbf_gym.envs.lidar_effects import Sweep
from zcbf_gym.envs.lidar_kernels import cast_rays, sensor_inside
from zcbf_gym.envs.lidar_model import LIDAR_BACKENDS, LidarConfig, ScanOutput
from zcbf_gym.envs.lidar_pymunk import PymunkLidar
from zcbf_gym.envs.lidar_reference import ReferenceCast, beam_terms
from zcbf_gym.envs.world import World

__all__ = ["LIDAR_BACKENDS", "Lidar", "LidarConfig", "PymunkLidar", "ScanOutput", "make_lidar"]


class Lidar:
    """Ray cast of the beams against the walls, polygon edges and circles.

    ``config.backend`` chooses the implementation: ``"numba"`` (the default) runs the
    compiled kernel :func:`zcbf_gym.envs.lidar_kernels.cast_rays` on the world's
    :attr:`~zcbf_gym.envs.world.World.shape_tables`; ``"numpy"`` runs the array passes
    of :class:`~zcbf_gym.envs.lidar_reference.ReferenceCast` (whose docstring states the
    method), kept as the reference the kernel is tested against. Both make the same
    candidate rows, culling and beam intervals, and agree to rounding.

    Args:
        config: beam layout and sensor model.
        world: the world to observe; its obstacle set is fixed at construction.
    """

    def __init__(self, config: LidarConfig, world: World) -> None:
        if not isinstance(config, LidarConfig):
            raise TypeError(f"Lidar.config must be a LidarConfig, got {type(config).__name__}")
        self.config = config
        self.world = world
        self._output = ScanOutput(config, world)
        self._ranges = np.empty(config.num_beams)
        self._compiled = config.backend == "numba"
        self._sweep: Sweep | None = None
        self._unmounted = config.mount == (0.0, 0.0, 0.0)
        if config.time_increment > 0.0:
            start = np.array((*world.robot_pose[:2], world.robot_heading_unwrapped))
            self._sweep = Sweep(config, world.control_period, start, self._compiled)
        if self._compiled:
            self._bind_kernel(world)
        else:
            self._reference = ReferenceCast(config, world)

    def _bind_kernel(self, world: World) -> None:
        tables, config = world.shape_tables, self.config
        terms, period = beam_terms(config)
        self._kernel_centres = world.centre_table
        self._inside_args = (
            tables.seg_start,
            tables.seg_normal,
            tables.seg_owner,
            tables.poly_bounds,
            tables.circle_owner,
            tables.circle_radius,
        )
        self._cast_args = (
            tables.seg_start,
            tables.seg_end,
            tables.seg_normal,
            tables.seg_owner,
            tables.circle_owner,
            tables.circle_radius,
            np.ascontiguousarray(terms[:, 1]),
            np.ascontiguousarray(terms[:, 2]),
            float(config.angle_increment),
            period,
            float(config.range_min),
            float(config.range_max),
            self._ranges,
        )

    # ------------------------------------------------------------ scanning
    def scan(self, rng: np.random.Generator | None = None) -> LaserScan:
        """One sweep at the world's current state.

        Args:
            rng: generator for noise, dropouts and mixed pixels (unused, and may be None,
                when all are off).
        """
        pose = self.world.robot_pose if self._unmounted else self._output.sensor_pose()
        ranges = self._ranges
        if self._sweep is not None:
            return self._scan_swept(pose, rng)
        if self._compiled:
            return self._scan_compiled(pose, rng)
        self._reference.cast(pose, ranges)
        return self._output.finish(ranges, rng)

    def sensor_pose(self) -> np.ndarray:
        """The laser's world pose now (the robot's true pose with the mount composed)."""
        return self._output.sensor_pose()

    def record_motion(self, u: np.ndarray) -> None:
        """The world just stepped with the input ``u = (v, w)``: remember the motion for
        the skew of the next sweeps (nothing to do when ``time_increment`` is 0)."""
        if self._sweep is not None:
            world = self.world
            pose = (*world.robot_pose[:2].tolist(), world.robot_heading_unwrapped)
            self._sweep.record(np.array(pose), u)

    def _scan_swept(self, pose: np.ndarray, rng: np.random.Generator | None) -> LaserScan:
        """A skewed sweep: every beam from its own pose and instant
        (:class:`~zcbf_gym.envs.lidar_effects.Sweep`)."""
        assert self._sweep is not None
        world, ranges = self.world, self._ranges
        x, y, _ = pose.tolist()
        t = world.shape_tables
        inside = (t.seg_start, t.seg_normal, t.seg_owner, t.poly_bounds, t.circle_owner)
        if sensor_inside(x, y, world.centre_table, *inside, t.circle_radius):
            ranges.fill(0.0)  # the sensor is inside a shape now: as pymunk, 0 everywhere
            return self._output.finish(ranges, rng)
        tables = (t.seg_start, t.seg_end, t.seg_normal, t.seg_owner, t.circle_owner)
        self._sweep.cast(
            world.centre_table, world.velocity_table(), (*tables, t.circle_radius), ranges
        )
        return self._output.finish(ranges, rng)

    def _scan_compiled(self, pose: np.ndarray, rng: np.random.Generator | None) -> LaserScan:
        x, y, theta = pose.tolist()
        centres = self._kernel_centres
        cfg = self.config
        if sensor_inside(x, y, centres, *self._inside_args):
            self._ranges.fill(0.0)  # as pymunk's segment query from inside a shape
            return self._output.finish(self._ranges, rng)
        cast_rays(x, y, theta + cfg.angle_min, centres, *self._cast_args)
        if self._output.random:
            return self._output.finish(self._ranges, rng)
        # The kernel applied the range limits: the rest of ScanOutput.finish is this.
        return self._output.wrap(self._ranges)


def make_lidar(config: LidarConfig, world: World) -> Lidar | PymunkLidar:
    """The LiDAR that ``config.backend`` names, observing ``world``."""
    return PymunkLidar(config, world) if config.backend == "pymunk" else Lidar(config, world)
