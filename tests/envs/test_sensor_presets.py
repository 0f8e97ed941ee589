"""Tests for zcbf_gym.envs.sensor_presets: named sensors through the env, and the default
env unchanged by the realism options (bit-identical observations)."""

from __future__ import annotations

import hashlib
import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from zcbf_gym.common import ROBOT_PRESETS
from zcbf_gym.envs.lidar import LidarConfig
from zcbf_gym.envs.navigation import NavigationEnv
from zcbf_gym.envs.odometry import ODOMETRY_PRESETS
from zcbf_gym.envs.sensor_presets import LIDAR_PRESETS, lidar_arg, odometry_arg

OFF = {
    "noise_per_metre": 0.0,
    "mixed_pixel_prob": 0.0,
    "time_increment": 0.0,
    "scan_time": 0.0,
    "mount": (0.0, 0.0, 0.0),
}
# sha256 of the observations (rounded to 1e-5) of run() below, recorded with the tree
# before the realism options (main at e576d74): the default env and one with the old
# noise and dropout model.
DIGEST_DEFAULT = "51e7187267cfaf7505f1382220571d31983156fc644e0ab9a193edfba14e9c9f"
DIGEST_NOISY = "54f92db38ffd3314d218a98b9f46ae124129e437c374e303557ac6d2025c51cd"


def run(**kwargs) -> np.ndarray:
    env = NavigationEnv(scenario="random", n_static=8, n_dynamic=4, **kwargs)
    actions = np.random.default_rng(0).uniform(-1, 1, size=(80, 2)).astype(np.float32)
    obs, _ = env.reset(seed=11)
    rows = [obs]
    for action in actions:
        obs, _, terminated, _, _ = env.step(action)
        rows.append(obs)
        if terminated:
            obs, _ = env.reset()
            rows.append(obs)
    return np.array(rows)


def digest(observations: np.ndarray) -> str:
    return hashlib.sha256(np.round(observations.astype(np.float64), 5).tobytes()).hexdigest()


def test_default_env_is_bit_identical_to_the_options_off_and_to_before() -> None:
    default = run()
    np.testing.assert_array_equal(default, run(lidar=OFF, odometry="exact"))
    np.testing.assert_array_equal(default, run(lidar=LidarConfig(), odometry={}))
    assert digest(default) == DIGEST_DEFAULT
    noisy = {"noise_std": 0.01, "dropout_prob": 0.05}
    assert digest(run(lidar=noisy)) == DIGEST_NOISY
    assert digest(run(lidar={**noisy, **OFF}, odometry="exact")) == DIGEST_NOISY


def test_presets_hold_the_datasheet_layouts() -> None:
    lds, urg, utm = (LIDAR_PRESETS[k] for k in ("lds-01", "hokuyo-urg-04lx", "hokuyo-utm-30lx"))
    assert (lds.num_beams, lds.range_min, lds.range_max, lds.scan_time) == (360, 0.12, 3.5, 0.2)
    assert urg.num_beams == 683 and urg.fov == pytest.approx(math.radians(240))
    assert (urg.range_min, urg.range_max, urg.scan_time) == (0.02, 5.6, 0.1)
    assert utm.num_beams == 1081 and utm.angle_increment == pytest.approx(math.radians(0.25))
    assert (utm.range_max, utm.scan_time) == (30.0, 0.025)
    for preset in LIDAR_PRESETS.values():
        assert (preset.num_beams - 1) * preset.time_increment <= preset.scan_time
    for preset in (urg, utm):
        assert preset.angles[0] == pytest.approx(-0.5 * preset.fov)  # urg_node: ccw, centred
    assert ROBOT_PRESETS["fast_diff_drive"].v_max == 1.0


def test_preset_arguments() -> None:
    assert lidar_arg("hokuyo-utm-30lx") is LIDAR_PRESETS["hokuyo-utm-30lx"]
    mounted = lidar_arg({"preset": "lds-01", "mount": (0.1, 0.0, math.pi)})
    assert mounted.mount == (0.1, 0.0, math.pi) and mounted.num_beams == 360
    narrow = lidar_arg({"preset": "hokuyo-utm-30lx", "fov": math.pi})
    assert narrow.angle_min == pytest.approx(-0.5 * math.pi)  # centred on the new fov
    assert odometry_arg("wheel") is ODOMETRY_PRESETS["wheel"]
    with pytest.raises(ValueError, match="lidar preset"):
        lidar_arg("sick-lms")
    with pytest.raises(ValueError, match="unknown LidarConfig fields"):
        lidar_arg({"preset": "lds-01", "beams": 3})
    with pytest.raises(ValueError, match="odometry preset"):
        odometry_arg("gps")


@pytest.mark.parametrize("lidar", sorted(LIDAR_PRESETS))
def test_presets_run_in_the_env_and_pass_check_env(lidar: str) -> None:
    env = gym.make(
        "zcbf_gym/Navigation-v0",
        lidar={"preset": lidar, "mount": (0.05, 0.0, 0.0)},
        odometry="wheel",
        robot="fast_diff_drive",
        n_static=6,
        n_dynamic=3,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=2)
    for _ in range(5):
        obs, *_ = env.step(np.array([1.0, 0.5], dtype=np.float32))
    scan = env.unwrapped.scan
    assert obs.shape == (LIDAR_PRESETS[lidar].num_beams + 4,)
    assert scan.time_increment == LIDAR_PRESETS[lidar].time_increment > 0.0
    assert scan.scan_time == LIDAR_PRESETS[lidar].scan_time
    sweep = (scan.num_beams - 1) * scan.time_increment
    assert env.unwrapped.scan_stamp == pytest.approx(env.unwrapped.sim_time - sweep)
    env.close()
