"""A mounted LiDAR: the filter composes FilterConfig.sensor_mount onto the robot pose."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zcbf_gym.common import ROBOT_PRESETS, LaserScan
from zcbf_gym.control import FilterConfig, SafetyFilter

ROBOT = ROBOT_PRESETS["turtlebot3_burger"]
MOUNT = (0.08, -0.03, math.pi / 2)


def _scan_of_disc(sensor: np.ndarray, centre: np.ndarray, radius: float) -> LaserScan:
    angles = np.arange(360) * 2 * math.pi / 360 + sensor[2]
    d = np.column_stack((np.cos(angles), np.sin(angles)))
    rel = centre - sensor[:2]
    proj = d @ rel
    disc = proj**2 - (rel @ rel - radius**2)
    hit = proj - np.sqrt(np.maximum(disc, 0.0))
    ranges = np.where((disc >= 0) & (hit > 0), hit, np.inf)
    return LaserScan(0.0, 2 * math.pi / 360, 0.12, 3.5, ranges)


def _compose(pose: np.ndarray, mount: tuple) -> np.ndarray:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.array(
        [pose[0] + c * mount[0] - s * mount[1], pose[1] + s * mount[0] + c * mount[1],
         pose[2] + mount[2]]
    )  # fmt: skip


def test_mounted_filter_sees_the_world_as_an_unmounted_one_at_the_sensor_pose() -> None:
    mounted = SafetyFilter(ROBOT, FilterConfig(sensor_mount=MOUNT))
    plain = SafetyFilter(ROBOT)
    centre = np.array([1.0, 0.5])
    for k in range(5):
        pose = np.array([0.02 * k, 0.0, 0.3])
        scan = _scan_of_disc(_compose(pose, MOUNT), centre, 0.2)
        _, with_mount = mounted.filter(np.array([0.1, 0.0]), scan, pose, 0.1 * k)
        _, at_sensor = plain.filter(np.array([0.1, 0.0]), scan, _compose(pose, MOUNT), 0.1 * k)
        np.testing.assert_array_equal(with_mount.perception.ellipses, at_sensor.perception.ellipses)
    # The disc is where it is in the world: the ellipse of its visible arc lies within
    # the disc's radius of its centre.
    assert np.hypot(*(with_mount.perception.centers[0] - centre)) < 0.2


def test_ignoring_the_mount_puts_the_obstacle_in_the_wrong_place() -> None:
    pose = np.array([0.0, 0.0, 0.0])
    scan = _scan_of_disc(_compose(pose, MOUNT), np.array([1.0, 0.5]), 0.2)
    _, diagnostics = SafetyFilter(ROBOT).filter(np.zeros(2), scan, pose, 0.0)
    assert np.hypot(*(diagnostics.perception.centers[0] - [1.0, 0.5])) > 0.3


@pytest.mark.parametrize(
    ("mount", "error"),
    [((0.0, 0.0), ValueError), ("abc", TypeError), ((0.0, True, 0.0), TypeError),
     ((3.0, 0.0, 0.0), ValueError), ((0.0, 0.0, math.nan), ValueError)],
)  # fmt: skip
def test_bad_mounts_are_refused(mount: object, error: type) -> None:
    with pytest.raises(error, match="sensor_mount"):
        FilterConfig(sensor_mount=mount)  # type: ignore[arg-type]
