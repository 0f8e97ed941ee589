"""EpisodeSensors: the scan and the odometry of an episode, and their random streams."""

from __future__ import annotations

import numpy as np

from zcbf_gym.common import ROBOT_PRESETS
from zcbf_gym.envs.lidar import LidarConfig
from zcbf_gym.envs.odometry import ODOMETRY_PRESETS
from zcbf_gym.envs.scenario import Arena, Circle, Obstacle, Scenario
from zcbf_gym.envs.sensors import EpisodeSensors
from zcbf_gym.envs.world import World

NOISY = LidarConfig(num_beams=90, noise_std=0.02, dropout_prob=0.1)
FORWARD_LEFT = np.array([0.2, 0.5])


def world() -> World:
    scenario = Scenario(
        arena=Arena(0.0, -2.0, 10.0, 2.0),
        obstacles=(Obstacle(Circle(0.3), (3.0, 0.5)),),
        start=(1.0, 0.0, 0.0),
        goals=((8.0, 0.0),),
    )
    return World(scenario, ROBOT_PRESETS["turtlebot3_burger"], np.random.default_rng(0))


def drive(odometry: str, steps: int = 5) -> tuple[EpisodeSensors, World, list[np.ndarray]]:
    w = world()
    sensors = EpisodeSensors(NOISY, ODOMETRY_PRESETS[odometry], w, np.random.default_rng(3))
    scans = [sensors.scan.ranges.copy()]
    for _ in range(steps):
        w.step(FORWARD_LEFT)
        sensors.update(FORWARD_LEFT)
        scans.append(sensors.scan.ranges.copy())
    return sensors, w, scans


def test_exact_odometry_reports_the_true_pose_in_a_fresh_array() -> None:
    sensors, w, _ = drive("exact")
    assert sensors.odometry is None
    estimate = sensors.pose_estimate
    np.testing.assert_array_equal(estimate, w.robot_pose)
    estimate[0] = 99.0
    assert w.robot_pose[0] != 99.0


def test_drifting_odometry_leaves_the_scans_as_they_were() -> None:
    _, _, exact_scans = drive("exact")
    wheel, w, wheel_scans = drive("wheel")
    assert wheel.odometry is not None
    assert not np.array_equal(wheel.pose_estimate, w.robot_pose)
    for a, b in zip(exact_scans, wheel_scans, strict=True):
        np.testing.assert_array_equal(a, b)


def test_update_takes_a_new_scan_from_the_moved_robot() -> None:
    sensors, w, scans = drive("exact", steps=3)
    assert not np.array_equal(scans[0], scans[-1])
    np.testing.assert_array_equal(sensors.sensor_pose(), w.robot_pose)  # no mount
