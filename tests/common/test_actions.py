"""validate_action: the one action check of NavigationEnv.step and SafetyFilterWrapper.step."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import zcbf_gym
from zcbf_gym.common.actions import validate_action
from zcbf_gym.envs.navigation import NavigationEnv
from zcbf_gym.envs.scenario import Arena, Scenario
from zcbf_gym.wrappers import SafetyFilterWrapper

gym.register_envs(zcbf_gym)

OPEN = Scenario(Arena(-3.0, -3.0, 6.0, 3.0), (), (0.0, 0.0, 0.0), ((4.0, 0.0),), name="open")

ACCEPTED = [
    np.array([0.5, -0.1]),
    np.array([0.5, -0.1], dtype=np.float32),
    np.array([1, 0], dtype=np.int64),
    np.array([1, 0], dtype=np.uint8),
    [0.5, -0.1],
    (1, 0),
    [np.float32(0.5), np.int16(-1)],
    [3.0, -7.0],  # outside [-1, 1]: clipped by the robot, not refused
]

REFUSED = [
    (["0.5", "0.1"], TypeError, "real"),
    ("ab", TypeError, "real"),
    (np.array(["0.5", "0.1"]), TypeError, "dtype"),
    ([0.5 + 1j, 0.1], TypeError, "complex"),
    (np.array([0.5 + 0j, 0.1]), TypeError, "complex"),
    ([True, False], TypeError, "bool"),
    (np.array([True, False]), TypeError, "bool"),
    (np.array([0.5, 0.1], dtype=object), TypeError, "object"),
    ([None, 0.1], TypeError, "NoneType"),
    (None, TypeError, "dtype object"),
    (np.zeros(3), ValueError, "shape"),
    (np.zeros((1, 2)), ValueError, "shape"),
    (0.5, ValueError, "shape"),
    ([np.nan, 0.0], ValueError, "finite"),
    (np.array([0.0, -np.inf]), ValueError, "finite"),
    ([10**400, 0], ValueError, "finite"),  # found by tests/fuzz: was an OverflowError
]


@pytest.mark.parametrize("action", ACCEPTED, ids=repr)
def test_real_pairs_are_accepted_as_float64_copies(action) -> None:
    result = validate_action(action)
    assert result.dtype == np.float64 and result.shape == (2,)
    np.testing.assert_array_equal(result, np.asarray(action, dtype=np.float64))
    if isinstance(action, np.ndarray):
        assert not np.shares_memory(result, action)


@pytest.mark.parametrize(("action", "error", "words"), REFUSED, ids=repr)
def test_garbage_is_refused_with_the_owner_named(action, error, words) -> None:
    with pytest.raises(error, match=f"my action.*{words}"):
        validate_action(action, "my action")


@pytest.fixture(scope="module")
def bare_env() -> NavigationEnv:
    env = NavigationEnv(OPEN)
    env.reset(seed=0)
    return env


@pytest.fixture(scope="module")
def filtered_env() -> SafetyFilterWrapper:
    env = SafetyFilterWrapper(gym.make("zcbf_gym/Navigation-v0", scenario=OPEN))
    env.reset(seed=0)
    return env


@pytest.mark.parametrize(("action", "error", "words"), REFUSED, ids=repr)
def test_bare_env_and_wrapper_refuse_the_same_actions(
    bare_env, filtered_env, action, error, words
) -> None:
    time = bare_env.sim_time
    with pytest.raises(error, match=f"NavigationEnv action.*{words}"):
        bare_env.step(action)
    with pytest.raises(error, match=f"SafetyFilterWrapper action.*{words}"):
        filtered_env.step(action)
    assert bare_env.sim_time == time  # refused before anything moved


def test_bare_env_and_wrapper_execute_int_lists_and_tuples(bare_env, filtered_env) -> None:
    for action in ([1, 0], (0, 1), np.array([1, 1], dtype=np.int32)):
        bare_env.step(action)
        filtered_env.step(action)
    np.testing.assert_allclose(
        bare_env.ground_truth()["robot_input"], bare_env.robot.action_to_input([1.0, 1.0])
    )
