"""run_episode records consistent per-step arrays, with and without the filter."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import zcbf_gym
from zcbf_gym.envs.scenario import Arena, Scenario
from zcbf_gym.evaluation import run_episode
from zcbf_gym.policies import GoToGoalPolicy, make_policy
from zcbf_gym.wrappers import SafetyFilterWrapper

gym.register_envs(zcbf_gym)
OPEN = Scenario(Arena(-4.0, -4.0, 5.0, 5.0), (), (0.0, 0.0, 0.0), ((1.0, 0.0), (1.0, 1.0)))


def make_env(filtered: bool, steps: int = 200) -> gym.Env:
    env = gym.make("zcbf_gym/Navigation-v0", scenario=OPEN, max_episode_steps=steps)
    return SafetyFilterWrapper(env) if filtered else env


@pytest.mark.parametrize("filtered", [False, True])
def test_record_is_consistent(filtered: bool) -> None:
    env = make_env(filtered)
    record = run_episode(env, make_policy("go-to-goal", env), seed=0)
    n = len(record.times)
    assert record.success and record.goal_times == tuple(sorted(record.goal_times))
    assert len(record.goal_times) == 2 and record.goal_times[-1] == record.times[-1]
    assert record.poses.shape == (n + 1, 3) and record.u_executed.shape == (n, 2)
    np.testing.assert_allclose(np.diff(record.times), 0.1, atol=1e-9)
    assert np.all(np.abs(record.u_executed[:, 0]) <= env.unwrapped.robot.v_max + 1e-12)
    summary = record.summary()
    json.dumps(summary)  # JSON-ready
    assert summary["steps"] == n and summary["goals_reached"] == 2
    if filtered:
        assert set(record.modes) <= {"goal-seeking", "exploration", "backup"}
        assert summary["filter_step_time"]["median"] > 0.0
    else:
        assert summary["filter_solve_time"] is None and not record.intervened.any()
        np.testing.assert_allclose(record.u_executed, record.u_nominal)


def test_go_to_goal_turns_toward_the_goal() -> None:
    env = make_env(False)
    observation, _ = env.reset(seed=0)
    policy = GoToGoalPolicy(env.unwrapped.robot, env.unwrapped.observation_layout)
    # The first goal, (1, 0), is straight ahead: full speed, no turn.
    action, _ = policy.predict(observation)
    np.testing.assert_allclose(action, [1.0, 0.0], atol=1e-6)


def test_unknown_policy_names_the_choices() -> None:
    with pytest.raises(ValueError, match="go-to-goal"):
        make_policy("teleport", make_env(False))
