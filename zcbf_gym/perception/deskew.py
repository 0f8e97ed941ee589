"""Scan deskewing: each beam put in the world frame with the sensor pose at its own instant.

A spinning LiDAR takes its beams one after the other, ``time_increment`` [s] apart
(:class:`~zcbf_gym.common.LaserScan`); the perception gets one pose per scan. On a robot
driving at 1 m/s a 10 Hz sweep of 0.067 s (Hokuyo URG-04LX) moves the sensor 6.7 cm
between its first and last beam, a 5 Hz one (LDS-01, 0.2 s) 20 cm, and turning at
2 rad/s a 0.2 s sweep turns by 0.4 rad: every point taken from the scan's one pose is
off by that much, differently on either side of the sweep's seam and differently as the
robot accelerates or turns, which moves static obstacles and walls from scan to scan
(measured on the ``perception_report.py --moving 12`` scenes: 8.6 % of the wall-chunk
track-frames dynamic without deskewing, 3.3 % with it).

The sensor's motion over the sweep is taken as constant: its world-frame rates
``(vx, vy, w)`` over the last scan period, from this scan's pose and the previous one
(:func:`sensor_rates`). Beam ``i`` is taken at ``tau_i = first_offset + i *
time_increment`` [s] from the pose's instant, and is put in the world frame from
``pose + rates * tau_i`` (first order in the sweep: a 0.4 rad turn over a 0.2 m arc
moves the chord's mid-point by 1 cm). ``PerceptionConfig.pose_beam`` says which beam the
pose belongs to: ``"last"`` (the env's ``odometry_pose`` and ``sim_time``, the newest
beam), ``first_offset = -(n - 1) time_increment``; ``"first"`` (a ROS stamp, beam 0,
with the pose interpolated at it), ``first_offset = 0``.

:func:`deskewed_points` is the numpy reference of
:func:`zcbf_gym.perception.kernels.scan.world_points_deskewed` (the same operations in
the same order).
"""

from __future__ import annotations

import math

import numpy as np

from zcbf_gym.common.laser_scan import LaserScan

TWO_PI = 2.0 * math.pi


def sensor_rates(pose: np.ndarray, previous: np.ndarray | None, dt: float) -> np.ndarray | None:
    """World-frame rates ``(vx [m/s], vy [m/s], w [rad/s])`` from ``previous`` to ``pose``
    over ``dt`` [s] (the turn wrapped to ``[-pi, pi]``); ``None`` without a previous pose
    or elapsed time."""
    if previous is None or not dt > 0.0:
        return None
    turn = math.remainder(float(pose[2] - previous[2]), math.tau)
    return np.array(
        [float(pose[0] - previous[0]) / dt, float(pose[1] - previous[1]) / dt, turn / dt]
    )


def first_beam_offset(scan: LaserScan, pose_beam: str) -> float:
    """``tau_0`` [s]: beam 0's time relative to the pose's (module docstring)."""
    if pose_beam == "first":
        return 0.0
    return -(scan.num_beams - 1) * scan.time_increment


def deskewed_points(
    scan: LaserScan, pose: np.ndarray, rates: np.ndarray, first_offset: float
) -> tuple[np.ndarray, np.ndarray]:
    """``(points (n_valid, 2) [m], bearings (n_valid,) [rad] in [0, 2 pi))`` of the valid
    readings, each from the pose at its beam's instant (module docstring)."""
    mask = scan.valid_mask()
    index = np.flatnonzero(mask)
    r = scan.ranges[mask]
    tau = first_offset + scan.time_increment * index
    x = pose[0] + rates[0] * tau
    y = pose[1] + rates[1] * tau
    theta = pose[2] + rates[2] * tau
    phi = (scan.angle_min + scan.angle_increment * index) + theta
    points = np.column_stack((x + r * np.cos(phi), y + r * np.sin(phi)))
    return points, np.mod(phi, TWO_PI)
