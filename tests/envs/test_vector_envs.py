"""Vectorized use: gym.make_vec (sync and async) and stable-baselines3's SubprocVecEnv."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import zcbf_gym  # noqa: F401  (registers the ids)

ENV_ID = "zcbf_gym/NavigationPaperDynamic-v0"


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec_steps_and_matches_single_envs(mode: str) -> None:
    envs = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode=mode)
    try:
        obs, infos = envs.reset(seed=[3, 4])
        assert obs.shape == (2, *envs.single_observation_space.shape)
        assert obs.dtype == np.float32
        actions = np.tile(np.array([[0.6, 0.2]], dtype=np.float32), (2, 1))
        for _ in range(3):
            obs, rewards, terminated, truncated, infos = envs.step(actions)
        assert rewards.shape == terminated.shape == truncated.shape == (2,)
        assert infos["min_clearance"].shape == (2,) and infos["cost"].dtype == np.float64
    finally:
        envs.close()
    # Sub-env i behaves like a single env with the same seed.
    single = gym.make(ENV_ID)
    expected, _ = single.reset(seed=4)
    for _ in range(3):
        expected, *_ = single.step(actions[1])
    np.testing.assert_array_equal(obs[1], expected)


def check_subproc_vec_env(env_id: str, start_method: str) -> None:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = make_vec_env(
        env_id,
        n_envs=2,
        seed=0,
        vec_env_cls=SubprocVecEnv,
        vec_env_kwargs={"start_method": start_method},
        env_kwargs={"goal_tolerance": 0.2},
    )
    try:
        obs = venv.reset()
        assert obs.shape == (2, *venv.observation_space.shape)
        for _ in range(3):
            obs, rewards, dones, infos = venv.step(np.zeros((2, 2), dtype=np.float32))
        assert rewards.shape == dones.shape == (2,)
        assert all("min_clearance" in info for info in infos)
        assert venv.get_attr("goal_tolerance") == [0.2, 0.2]
    finally:
        venv.close()


def test_stable_baselines3_subproc_vec_env_forked() -> None:
    # Forked workers inherit the registry filled by ``import zcbf_gym``.
    check_subproc_vec_env(ENV_ID, "fork")


@pytest.mark.slow
def test_stable_baselines3_subproc_vec_env_forkserver() -> None:
    # SB3's default start method runs fresh interpreters that have not imported zcbf_gym:
    # the "module:id" form makes gym.make import it there first.
    check_subproc_vec_env(f"zcbf_gym:{ENV_ID}", "forkserver")
