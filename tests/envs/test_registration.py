"""Registration: ids, idempotence, gym.register_envs, TimeLimit and kwargs of each id."""

from __future__ import annotations

import importlib

import gymnasium as gym
import pytest

import zcbf_gym
from zcbf_gym.envs.navigation import NavigationEnv
from zcbf_gym.envs.registration import CONVENIENCE_IDS, MAX_EPISODE_STEPS, register_envs

ALL_IDS = ["zcbf_gym/Navigation-v0", *CONVENIENCE_IDS]


def test_import_registers_every_id_once() -> None:
    for env_id in ALL_IDS:
        assert env_id in gym.registry
    specs = {env_id: gym.spec(env_id) for env_id in ALL_IDS}
    register_envs()
    importlib.reload(zcbf_gym)  # re-running the import-time registration is harmless
    gym.register_envs(zcbf_gym)
    assert {env_id: gym.spec(env_id) for env_id in ALL_IDS} == specs


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_every_id_makes_a_time_limited_navigation_env(env_id: str) -> None:
    env = gym.make(env_id)
    assert isinstance(env.unwrapped, NavigationEnv)
    assert env.spec.max_episode_steps == MAX_EPISODE_STEPS
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and info["goal_index"] == 0
    expected = gym.spec(env_id).kwargs.get("scenario", "random")
    if expected != "random":
        assert env.unwrapped.scenario.name == expected
    env.close()


def test_make_passes_keyword_arguments_through() -> None:
    env = gym.make("zcbf_gym/Navigation-v0", scenario="paper-static-5", goal_tolerance=0.25)
    assert env.unwrapped.goal_tolerance == 0.25
    with pytest.raises(ValueError, match="not_an_argument"):
        gym.make("zcbf_gym/Navigation-v0", not_an_argument=1)
