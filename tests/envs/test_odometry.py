"""Tests for zcbf_gym.envs.odometry: the drift model's statistics, and the env's use of it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zcbf_gym.envs.navigation import NavigationEnv
from zcbf_gym.envs.odometry import ODOMETRY_PRESETS, Odometry, OdometryConfig

RUNS = 600


def drive(config: OdometryConfig, steps: int, forward: float, turn: float, seed: int):
    """Final (odometry - true) pose error after ``steps`` steps of ``forward`` [m] and
    ``turn`` [rad] each, along exact arcs (chords here: the model sees only the poses)."""
    pose = np.zeros(3)
    odometry = Odometry(config, pose, np.random.default_rng(seed))
    for _ in range(steps):
        x, y, theta = pose.tolist()
        pose = np.array(
            (x + forward * math.cos(theta), y + forward * math.sin(theta), theta + turn)
        )
        odometry.update(pose, float(pose[2]))
    error = odometry._pose - pose  # unwrapped headings: no wrap in the difference
    return error, odometry


def errors(config: OdometryConfig, steps: int, forward: float, turn: float) -> np.ndarray:
    return np.array([drive(config, steps, forward, turn, seed)[0] for seed in range(RUNS)])


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        ({"translation_noise": -0.1}, ValueError),
        ({"heading_noise_per_rotation": math.nan}, ValueError),
        ({"heading_noise_per_distance": "0.1"}, TypeError),
    ],
)
def test_config_is_validated(kwargs: dict, error: type) -> None:
    with pytest.raises(error, match=next(iter(kwargs))):
        OdometryConfig(**kwargs)


def test_presets() -> None:
    assert ODOMETRY_PRESETS["exact"].exact and OdometryConfig().exact
    assert not ODOMETRY_PRESETS["wheel"].exact


def test_translation_drift_matches_the_model() -> None:
    """Straight ahead for D = 4 m: along-track std translation_noise * sqrt(D), heading
    std heading_noise_per_distance * sqrt(D), whatever the step length."""
    config = OdometryConfig(translation_noise=0.05, heading_noise_per_distance=0.02)
    for steps, forward in ((40, 0.1), (10, 0.4)):
        error = errors(config, steps, forward, 0.0)
        assert error[:, 0].std() == pytest.approx(0.05 * 2.0, rel=0.12)
        assert error[:, 2].std() == pytest.approx(0.02 * 2.0, rel=0.12)
        assert abs(error[:, 0].mean()) < 0.02 and abs(error[:, 2].mean()) < 0.006
        # Heading errors bend the path: the lateral error is ~ D * heading error / sqrt(3).
        assert error[:, 1].std() == pytest.approx(4.0 * 0.04 / math.sqrt(3.0), rel=0.2)


def test_rotation_drift_matches_the_model() -> None:
    """Turning on the spot by 2 pi: heading std heading_noise_per_rotation * sqrt(2 pi),
    no position error."""
    config = ODOMETRY_PRESETS["wheel"]
    error = errors(config, 20, 0.0, math.pi / 10)
    expected = config.heading_noise_per_rotation * math.sqrt(2.0 * math.pi)
    assert error[:, 2].std() == pytest.approx(expected, rel=0.12)
    assert np.abs(error[:, :2]).max() == 0.0


def test_drift_grows_with_distance() -> None:
    config = ODOMETRY_PRESETS["wheel"]
    spread = [np.hypot(*errors(config, steps, 0.1, 0.05)[:, :2].T).mean() for steps in (10, 40)]
    assert spread[1] > 2.5 * spread[0]  # ~ D^1.5 once heading errors dominate, >= D^0.5


def test_distance_and_rotation_are_accumulated() -> None:
    _, odometry = drive(ODOMETRY_PRESETS["wheel"], 10, 0.1, -0.2, 0)
    assert odometry.distance == pytest.approx(1.0) and odometry.rotation == pytest.approx(2.0)


# ---------------------------------------------------------------- through the env
def run_env(odometry, seed: int = 4, steps: int = 60):
    env = NavigationEnv(scenario="paper-static-1", robot="fast_diff_drive", odometry=odometry)
    env.reset(seed=seed)
    gaps = []
    for _ in range(steps):
        _, _, terminated, _, _ = env.step(np.array([0.6, 0.3], dtype=np.float32))
        truth = env.ground_truth()["robot_pose"]
        gaps.append(np.hypot(*(env.odometry_pose - truth)[:2]))
        if terminated:
            break
    return np.array(gaps), env


def test_env_odometry_drifts_while_the_world_keeps_the_true_pose() -> None:
    exact, env_exact = run_env(None)
    drift, env = run_env("wheel")
    assert np.all(exact == 0.0)
    np.testing.assert_array_equal(  # the world moved exactly as without drift
        env.ground_truth()["robot_pose"], env_exact.ground_truth()["robot_pose"]
    )
    assert drift[-1] > 0.0 and drift[len(drift) // 2 :].mean() > drift[: len(drift) // 4].mean()
    again, _ = run_env("wheel")
    np.testing.assert_array_equal(drift, again)  # seeded
    other, _ = run_env("wheel", seed=5)
    assert not np.array_equal(drift, other)


def test_env_goal_observation_comes_from_odometry() -> None:
    _, env = run_env({"translation_noise": 0.2, "heading_noise_per_rotation": 0.2})
    obs = env._observe(env.odometry_pose)
    last, _, _, _, _ = env.step(np.zeros(2, dtype=np.float32))
    np.testing.assert_array_equal(last[-4:-2], env._observe(env.odometry_pose)[-4:-2])
    assert not np.array_equal(last[-4:-2], env._observe(env.ground_truth()["robot_pose"])[-4:-2])
    assert obs.shape == last.shape
