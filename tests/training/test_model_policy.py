"""Saved PPO models as evaluation policies: registry, spaces check, run_episode."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO

import zcbf_gym  # noqa: F401  (registers the ids)
from zcbf_gym.evaluation import run_episode
from zcbf_gym.policies import POLICIES, make_policy, register_model_policy
from zcbf_gym.training.policy import SB3Policy, load_model_policy, trained_filter_method


@pytest.fixture(scope="module")
def saved_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    env = gym.make("zcbf_gym/Navigation-v0", scenario="paper-static-1")
    path = tmp_path_factory.mktemp("model") / "model.zip"
    PPO("MlpPolicy", env, n_steps=16, batch_size=16, seed=3, device="cpu").save(path)
    env.close()
    return path


def test_registered_model_acts_like_the_model(saved_model: Path) -> None:
    env = gym.make("zcbf_gym/Navigation-v0", scenario="paper-static-1", max_episode_steps=6)
    name = register_model_policy(saved_model)
    try:
        assert name == f"ppo:{saved_model}" and name in POLICIES
        policy = make_policy(name, env)
        assert isinstance(policy, SB3Policy)
        observation, _ = env.reset(seed=0)
        action, _ = policy.predict(observation)
        expected, _ = PPO.load(saved_model, device="cpu").predict(observation, deterministic=True)
        assert action.dtype == np.float32 and action.shape == (2,)
        np.testing.assert_array_equal(action, expected)
        record = run_episode(env, policy, seed=0)
        assert len(record.times) == 6 and record.truncated
    finally:
        POLICIES.pop(name, None)
        env.close()


def test_custom_name(saved_model: Path) -> None:
    try:
        assert register_model_policy(saved_model, name="my-ppo") == "my-ppo"
        assert "my-ppo" in POLICIES
    finally:
        POLICIES.pop("my-ppo", None)


def test_spaces_must_match(saved_model: Path) -> None:
    env = gym.make("zcbf_gym/Navigation-v0", scenario="paper-static-1", lidar={"num_beams": 90})
    with pytest.raises(ValueError, match=r"observation_space shape \(364,\).*\(94,\)"):
        load_model_policy(saved_model, env)
    env.close()


def test_missing_model_file(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"nope\.zip"):
        load_model_policy(tmp_path / "nope.zip")
    with pytest.raises(FileNotFoundError, match=r"nope\.zip"):
        register_model_policy(tmp_path / "nope.zip")


def test_trained_filter_method_reads_the_run_summary(tmp_path: Path) -> None:
    (tmp_path / "checkpoints").mkdir()
    assert trained_filter_method(tmp_path / "model.zip") is None
    summary = {"config": {"filter_method": "mpc-zone"}}
    (tmp_path / "training.json").write_text(json.dumps(summary))
    assert trained_filter_method(tmp_path / "model.zip") == "mpc-zone"
    assert trained_filter_method(tmp_path / "checkpoints" / "ppo_10_steps.zip") == "mpc-zone"
    (tmp_path / "training.json").write_text("{not json")
    assert trained_filter_method(tmp_path / "model.zip") is None
