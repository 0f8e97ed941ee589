"""NavigationEnv arguments: generator settings with a fixed scenario are named in a warning."""

from __future__ import annotations

import warnings

import gymnasium as gym
import pytest

import zcbf_gym
from zcbf_gym.envs.generator import GeneratorConfig
from zcbf_gym.envs.navigation import NavigationEnv

gym.register_envs(zcbf_gym)


@pytest.mark.parametrize(
    ("scenario", "kwargs", "named"),
    [
        (
            "paper-static-1",
            {"n_static": 3},
            r"\['n_static'\] are ignored with the fixed "
            r"scenario 'paper-static-1'",
        ),
        (
            "paper-dynamic",
            {"generator": {"n_dynamic": 1}, "min_gap": 0.5},
            r"\['min_gap', "
            r"'n_dynamic'\]",
        ),
        (GeneratorConfig(), {"n_goals": 2}, r"\['n_goals'\] are ignored with a GeneratorConfig"),
    ],
)
def test_generator_settings_with_a_fixed_scenario_warn_naming_them(scenario, kwargs, named):
    with pytest.warns(UserWarning, match=named):
        NavigationEnv(scenario, **kwargs)


def test_settings_still_apply_after_switching_to_random():
    with pytest.warns(UserWarning, match="n_static"):
        env = gym.make("zcbf_gym/Navigation-v0", scenario="paper-static-1", n_static=0)
    env.reset(seed=0, options={"scenario": "random"})
    assert env.unwrapped.scenario.static_obstacles == ()


def test_random_scenarios_and_no_settings_do_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        NavigationEnv("random", n_static=3)
        NavigationEnv("paper-static-1")
