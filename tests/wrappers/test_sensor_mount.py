"""SafetyFilterWrapper takes the env's LiDAR mount, and refuses a contradicting one."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import zcbf_gym
from zcbf_gym.control import FilterConfig
from zcbf_gym.wrappers import SafetyFilterWrapper

gym.register_envs(zcbf_gym)
MOUNT = (0.05, 0.0, math.pi / 6)


def _env() -> gym.Env:
    return gym.make(
        "zcbf_gym/Navigation-v0", scenario="random", n_static=12, n_dynamic=0,
        lidar={"mount": MOUNT}, max_episode_steps=200,
    )  # fmt: skip


def test_the_wrapper_adopts_the_env_mount() -> None:
    wrapped = SafetyFilterWrapper(_env())
    assert wrapped.safety_filter.config.sensor_mount == MOUNT
    with_config = SafetyFilterWrapper(_env(), config=FilterConfig(gamma=1.0))
    assert with_config.safety_filter.config.sensor_mount == MOUNT
    assert with_config.safety_filter.config.gamma == 1.0
    with pytest.raises(ValueError, match="differs from the env's LiDAR mount"):
        SafetyFilterWrapper(_env(), config=FilterConfig(sensor_mount=(0.0, 0.0, 0.1)))


def test_driving_straight_ahead_with_a_mounted_lidar_never_collides() -> None:
    env = SafetyFilterWrapper(_env())
    for seed in range(3):
        env.reset(seed=seed)
        for _ in range(200):
            _, _, terminated, truncated, info = env.step(np.array([1.0, 0.0]))
            assert not info["collision"]
            if terminated or truncated:
                break
    env.close()
