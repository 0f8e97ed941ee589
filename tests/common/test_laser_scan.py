"""LaserScan: ROS conventions, validation and the world-frame transform."""

import numpy as np
import pytest

from zcbf_gym.common import LaserScan


def make_scan(ranges, **kwargs) -> LaserScan:
    fields = dict(angle_min=0.0, angle_increment=np.pi / 2, range_min=0.1, range_max=5.0)
    fields.update(kwargs)
    return LaserScan(ranges=np.asarray(ranges, dtype=float), **fields)


def test_valid_mask_drops_what_ros_drops():
    scan = make_scan([1.0, np.nan, np.inf, -np.inf, 0.05, 5.0, 5.01, 0.1])
    np.testing.assert_array_equal(
        scan.valid_mask(), [True, False, False, False, False, True, False, True]
    )


def test_ranges_are_a_read_only_copy():
    ranges = np.array([1.0, 2.0])
    scan = make_scan(ranges)
    ranges[0] = 9.0
    assert scan.ranges[0] == 1.0
    with pytest.raises(ValueError):
        scan.ranges[0] = 3.0


def test_to_points_in_sensor_and_world_frames():
    scan = make_scan([1.0, 2.0, np.inf, 1.0])
    np.testing.assert_allclose(scan.to_points(), [[1, 0], [0, 2], [0, -1]], atol=1e-12)
    pose = (1.0, -1.0, np.pi / 2)  # rotate by +90 deg, then translate
    np.testing.assert_allclose(scan.to_points(pose), [[1, 0], [-1, -1], [2, -1]], atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"angle_increment": 0.0}, "angle_increment"),
        ({"range_min": -0.1}, "range_min"),
        ({"range_max": 0.05}, "range_max"),
        ({"angle_min": np.nan}, "angle_min"),
        ({"range_max": 10**400}, "range_max"),  # found by tests/fuzz: was an OverflowError
    ],
)
def test_malformed_scans_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        make_scan([1.0], **kwargs)


def test_ranges_must_be_one_dimensional():
    with pytest.raises(ValueError, match="1-D"):
        make_scan([[1.0, 2.0]])


def test_ranges_beyond_the_float_range_are_a_value_error():
    # Found by tests/fuzz: np.array([10**400], dtype=float) raised OverflowError.
    with pytest.raises(ValueError, match=r"LaserScan\.ranges"):
        LaserScan(0.0, 0.1, 0.0, 5.0, [1.0, 10**400])
