"""NavigationEnv arguments: generator settings with a fixed scenario are named in a warning;
the scenario source resolves a fixed spec once and draws a random one on every reset."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import zcbf_gym
from zcbf_gym.envs.env_config import ScenarioSource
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


def test_scenario_source_resolves_a_fixed_scenario_once() -> None:
    source = ScenarioSource("paper-static-1", {})
    first = source.draw(np.random.default_rng(0))
    assert first.name == "paper-static-1"
    assert source.draw(np.random.default_rng(1)) is first


def test_scenario_source_draws_a_random_scenario_from_the_generator() -> None:
    source = ScenarioSource("random", {"n_static": 2, "n_dynamic": 1})
    a, b = (source.draw(np.random.default_rng(seed)) for seed in (0, 1))
    assert a == source.draw(np.random.default_rng(0)) and a != b
    assert len(a.obstacles) == 3
    source.set(GeneratorConfig(n_static=0, n_dynamic=0))
    assert source.draw(np.random.default_rng(0)).obstacles == ()


def test_scenario_source_keeps_its_spec_when_a_new_one_is_bad() -> None:
    source = ScenarioSource("paper-static-1", {})
    with pytest.raises(ValueError, match="no-such-layout"):
        source.set("no-such-layout")
    assert source.draw(np.random.default_rng(0)).name == "paper-static-1"
