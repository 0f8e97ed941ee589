"""LidarConfig's upper bounds: beam count, range, noise and angle_min within one turn."""

from __future__ import annotations

import math

import pytest

from zcbf_gym.envs.lidar_model import MAX_BEAMS, MAX_NOISE_FRACTION, MAX_RANGE, LidarConfig
from zcbf_gym.envs.navigation import NavigationEnv


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        (
            {"noise_std": 1e6},
            ValueError,
            r"noise_std must be a real number in \[0, 0.1 range_max\] = \[0, 0.35\]",
        ),
        (
            {"num_beams": 10**6},
            ValueError,
            r"num_beams must be an int in \[1, 10000\], got 1000000",
        ),
        ({"angle_min": 1e12}, ValueError, r"angle_min must be a real number in \[-2 pi, 2 pi\]"),
        ({"angle_min": -7.0}, ValueError, r"angle_min must be a real number in \[-2 pi, 2 pi\]"),
        ({"angle_min": "0"}, TypeError, "angle_min must be a real number"),
        (
            {"range_max": 1e9},
            ValueError,
            r"range_max must be a real number in \(range_min, 100.0\]",
        ),
        (
            {"range_max": 0.1},
            ValueError,
            r"range_max must be a real number in \(range_min, 100.0\]",
        ),
    ],
)
def test_garbage_is_refused_naming_the_field_and_range(kwargs, error, message) -> None:
    with pytest.raises(error, match=f"LidarConfig.{message}"):
        LidarConfig(**kwargs)


def test_the_bounds_themselves_are_accepted() -> None:
    config = LidarConfig(num_beams=MAX_BEAMS, range_max=MAX_RANGE, angle_min=-2 * math.pi)
    assert config.angles.size == MAX_BEAMS
    LidarConfig(noise_std=MAX_NOISE_FRACTION * 3.5, angle_min=2 * math.pi)
    # Real scanners: a Hokuyo UTM-30LX (1081 beams, 270 deg, 30 m) fits.
    LidarConfig(num_beams=1081, fov=math.radians(270.0), range_max=30.0, noise_std=0.03)


def test_the_env_refuses_the_same_through_its_dict_argument() -> None:
    with pytest.raises(ValueError, match=r"LidarConfig\.noise_std"):
        NavigationEnv("paper-static-1", lidar={"noise_std": 1e6})
