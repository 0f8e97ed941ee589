"""The bag reader's sensor poses: /tf chains, odometry plus a mount, and the shared bag."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from support.bag_writer import BagWriter

from zcbf_gym.perception.readers import read_recording
from zcbf_gym.perception.rosbag import read_scans
from zcbf_gym.perception.transforms import compose

pytest.importorskip("rosbags")


def _turning_base(t: float) -> np.ndarray:
    """A base driving a 1 m circle at 0.5 rad/s."""
    return np.array([math.sin(0.5 * t), 1.0 - math.cos(0.5 * t), 0.5 * t])


@pytest.fixture(scope="module")
def tf_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    writer = BagWriter()
    writer.transform(0.0, "base_link", "laser", (0.15, 0.02, 0.1), static=True)
    writer.transform(0.0, "map", "odom", (1.0, -1.0, 0.3), static=True)
    for k in range(21):
        writer.transform(k * 0.1, "odom", "base_link", _turning_base(k * 0.1))
    for k in range(25):  # the last 4 scans lie after the last transform
        writer.scan(k * 0.1 + 0.05, np.full(16, 2.0))
    return writer.write(tmp_path_factory.mktemp("bags") / "tf.bag")


def test_tf_chain_is_interpolated_at_each_scan_stamp(tf_bag: Path) -> None:
    scans = list(read_recording(tf_bag))
    assert len(scans) == 25
    assert {s.frame_id for s in scans} == {"laser"}
    for recorded in scans[:20]:
        # Linear interpolation of a 0.1 s chord of the circle: within 1 mm of the arc.
        expected = compose(_turning_base(recorded.stamp), np.array([0.15, 0.02, 0.1]))
        np.testing.assert_allclose(recorded.pose[:2], expected[:2], atol=1e-3)
        assert recorded.pose[2] == pytest.approx(expected[2], abs=1e-9)
    assert all(s.pose is None for s in scans[20:])


def test_world_frame_can_be_the_map_above_odom(tf_bag: Path) -> None:
    first = next(read_scans(tf_bag, world_frame="map"))
    in_odom = compose(_turning_base(first.stamp), np.array([0.15, 0.02, 0.1]))
    expected = compose(np.array([1.0, -1.0, 0.3]), in_odom)
    np.testing.assert_allclose(first.pose, expected, atol=1e-3)


def test_odometry_topic_plus_mount(tmp_path: Path) -> None:
    writer = BagWriter()
    for k in range(11):
        writer.odometry(k * 0.1, (0.2 * k * 0.1, 0.0, math.pi / 2))
    for k in range(10):
        writer.scan(k * 0.1 + 0.05, np.full(8, 1.0))
    path = writer.write(tmp_path / "odom.bag")
    scans = list(read_scans(path, mount=(0.1, 0.0, 0.0)))  # "auto" finds /odom
    for recorded in scans:
        np.testing.assert_allclose(
            recorded.pose, [0.2 * recorded.stamp, 0.1, math.pi / 2], atol=1e-9
        )
    assert all(s.pose is None for s in read_scans(path, pose_source="none"))
    with pytest.raises(ValueError, match="mount"):
        next(read_scans(path, mount=(0.0, math.nan, 0.0)))
    with pytest.raises(ValueError, match="pose_source"):
        next(read_scans(path, pose_source="gps"))
    with pytest.raises(ValueError, match="'/wheel' not in"):
        next(read_scans(path, pose_source="odometry", odometry_topic="/wheel"))
