"""The planar transform tree: composition, inversion and interpolation along a chain."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zcbf_gym.perception.transforms import TransformBuffer, compose, invert, quaternion_yaw


def test_compose_with_inverse_is_identity() -> None:
    pose = np.array([1.0, -2.0, 0.7])
    np.testing.assert_allclose(compose(pose, invert(pose)), 0.0, atol=1e-12)
    np.testing.assert_allclose(compose(invert(pose), pose), 0.0, atol=1e-12)


def test_compose_rotates_the_child_offset() -> None:
    # A laser 0.1 m ahead of a base that faces +y sits 0.1 m along +y.
    np.testing.assert_allclose(
        compose(np.array([1.0, 1.0, math.pi / 2]), np.array([0.1, 0.0, 0.0])),
        [1.0, 1.1, math.pi / 2],
        atol=1e-12,
    )


def test_quaternion_yaw_of_a_rotation_about_z() -> None:
    yaw = 2.5
    assert quaternion_yaw(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)) == pytest.approx(yaw)


def test_chain_is_interpolated_at_the_stamp_and_composed_with_static_edges() -> None:
    buffer = TransformBuffer(max_gap=1.0)
    buffer.add("base_link", "laser", 0.0, np.array([0.2, 0.0, 0.0]), static=True)
    buffer.add("odom", "base_link", 0.0, np.array([0.0, 0.0, 0.0]), static=False)
    buffer.add("odom", "base_link", 1.0, np.array([1.0, 0.0, math.pi / 2]), static=False)
    pose = buffer.lookup("odom", "laser", 0.5)
    expected = compose(np.array([0.5, 0.0, math.pi / 4]), np.array([0.2, 0.0, 0.0]))
    np.testing.assert_allclose(pose, expected, atol=1e-12)
    # The inverse lookup gives the inverse transform.
    np.testing.assert_allclose(compose(buffer.lookup("laser", "odom", 0.5), pose), 0.0, atol=1e-12)


def test_yaw_is_interpolated_along_the_shorter_arc() -> None:
    buffer = TransformBuffer()
    buffer.add("odom", "base", 0.0, np.array([0.0, 0.0, math.pi - 0.1]), static=False)
    buffer.add("odom", "base", 1.0, np.array([0.0, 0.0, -math.pi + 0.1]), static=False)
    assert abs(abs(buffer.lookup("odom", "base", 0.5)[2]) - math.pi) < 1e-9


def test_no_transform_outside_the_samples_in_a_gap_or_without_a_chain() -> None:
    buffer = TransformBuffer(max_gap=0.5)
    for stamp in (0.0, 0.2, 2.0):
        buffer.add("odom", "base", stamp, np.array([stamp, 0.0, 0.0]), static=False)
    assert buffer.lookup("odom", "base", -0.1) is None
    assert buffer.lookup("odom", "base", 2.1) is None
    assert buffer.lookup("odom", "base", 1.0) is None  # the 1.8 s gap
    assert buffer.lookup("map", "base", 0.1) is None
    np.testing.assert_allclose(buffer.lookup("odom", "base", 0.1), [0.1, 0.0, 0.0])


def test_a_frame_with_two_parents_is_refused() -> None:
    buffer = TransformBuffer()
    buffer.add("odom", "base", 0.0, np.zeros(3), static=False)
    with pytest.raises(ValueError, match="two parents"):
        buffer.add("map", "base", 0.0, np.zeros(3), static=False)


def test_max_gap_must_be_positive() -> None:
    with pytest.raises(ValueError, match="max_gap"):
        TransformBuffer(max_gap=0.0)
