"""Named real sensors: LiDAR models and odometry, and the env arguments that accept them.

The LiDAR numbers are typical datasheet values (the manufacturers' specification sheets
of the ROBOTIS LDS-01 and the Hokuyo URG-04LX and UTM-30LX). A datasheet's accuracy or
repeatability band is taken as one standard deviation of the range noise (pessimistic
when it is a 3-sigma band). ``time_increment`` is the scan period divided by the steps of
one full revolution, as the ROS drivers (``hls_lfcd_lds_driver``, ``urg_node``) report it.
Mixed-pixel rates and dropout rates are not on datasheets: the values here are of the
order seen on Hokuyo scanners at depth edges and on dark or glancing surfaces.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from zcbf_gym.common.validation import check_choice, check_known_keys
from zcbf_gym.envs.env_config import dataclass_arg
from zcbf_gym.envs.lidar_model import LidarConfig
from zcbf_gym.envs.odometry import ODOMETRY_PRESETS, OdometryConfig

LIDAR_PRESETS: dict[str, LidarConfig] = {
    # ROBOTIS LDS-01 (TurtleBot3): 300 rpm = 5 Hz, 360 beams at 1 deg, 0.12-3.5 m;
    # precision +-10 mm up to 0.5 m, +-3.5 % from 0.5 m to 3.5 m.
    "lds-01": LidarConfig(
        num_beams=360,
        range_min=0.12,
        range_max=3.5,
        noise_std=0.010,
        noise_per_metre=0.035,
        dropout_prob=0.01,
        mixed_pixel_prob=0.5,
        time_increment=0.2 / 360,
        scan_time=0.2,
    ),
    # Hokuyo URG-04LX: 10 Hz, 683 beams over 240 deg (0.352 deg, 1024 steps a turn),
    # 20-5600 mm; accuracy +-10 mm up to 1 m, 1 % of the range beyond.
    "hokuyo-urg-04lx": LidarConfig(
        num_beams=683,
        fov=math.radians(240.0),
        range_min=0.02,
        range_max=5.6,
        noise_std=0.010,
        noise_per_metre=0.010,
        dropout_prob=0.005,
        mixed_pixel_prob=0.5,
        time_increment=0.1 / 1024,
        scan_time=0.1,
    ),
    # Hokuyo UTM-30LX: 40 Hz, 1081 beams over 270 deg (0.25 deg, 1440 steps a turn),
    # 0.1-30 m; accuracy +-30 mm up to 10 m (+-50 mm to 30 m: the floor covers it).
    "hokuyo-utm-30lx": LidarConfig(
        num_beams=1081,
        fov=math.radians(270.0),
        range_min=0.1,
        range_max=30.0,
        noise_std=0.030,
        noise_per_metre=0.0017,
        dropout_prob=0.002,
        mixed_pixel_prob=0.5,
        time_increment=0.025 / 1440,
        scan_time=0.025,
    ),
}
"""Named LiDAR models, usable as ``NavigationEnv(lidar="hokuyo-utm-30lx")`` or as
``lidar={"preset": "lds-01", "mount": (0.1, 0.0, 0.0), ...}`` (the other keys override)."""


def preset_arg(name: str, value: Any, cls: type, presets: Mapping[str, Any]) -> Any:
    """``cls`` from a preset name, a dict of fields (with an optional ``"preset"`` key to
    start from), an instance, or ``None`` (the defaults)."""
    if isinstance(value, str):
        return presets[check_choice("NavigationEnv", f"{name} preset", value, sorted(presets))]
    if isinstance(value, Mapping) and "preset" in value:
        base = preset_arg(name, value["preset"], cls, presets)
        overrides = {key: item for key, item in value.items() if key != "preset"}
        known = {item.name for item in dataclasses.fields(cls)} | {"preset"}
        check_known_keys("NavigationEnv", name, overrides, known, what=f"{cls.__name__} fields")
        if "angle_min" not in overrides and {"fov", "clockwise"} & set(overrides):
            overrides["angle_min"] = None  # the new field of view's default, not the preset's
        return dataclasses.replace(base, **overrides)
    return dataclass_arg(name, value, cls)


def lidar_arg(value: Any) -> LidarConfig:
    """The env's ``lidar`` argument (see :func:`preset_arg`, :data:`LIDAR_PRESETS`)."""
    return preset_arg("lidar", value, LidarConfig, LIDAR_PRESETS)


def odometry_arg(value: Any) -> OdometryConfig:
    """The env's ``odometry`` argument (see :func:`preset_arg`, :data:`ODOMETRY_PRESETS`)."""
    return preset_arg("odometry", value, OdometryConfig, ODOMETRY_PRESETS)
