"""GoalProgress: goals in order, the reward terms, the episode's end and the info dict."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zcbf_gym.envs.env_config import RewardConfig
from zcbf_gym.envs.goal_progress import GoalProgress

WEIGHTS = RewardConfig(progress_weight=2.0, goal_bonus=5.0, collision_penalty=7.0, time_cost=0.5)
GOALS = ((2.0, 0.0), (2.0, 3.0))


def progress() -> GoalProgress:
    return GoalProgress(GOALS, 0.1, WEIGHTS, np.array([0.0, 0.0, 0.0]))


def test_an_approach_earns_the_progress_minus_the_time_cost() -> None:
    goals = progress()
    reward, reached, terminated = goals.score(np.array([0.5, 0.0, 1.0]), False)
    assert reward == pytest.approx(2.0 * 0.5 - 0.5)
    assert not reached and not terminated and goals.index == 0


def test_goals_are_reached_in_order_and_the_last_one_terminates() -> None:
    goals = progress()
    reward, reached, terminated = goals.score(np.array([1.95, 0.0, 0.0]), False)
    assert reached and not terminated and goals.index == 1
    assert reward == pytest.approx(2.0 * 1.95 - 0.5 + 5.0)
    np.testing.assert_array_equal(goals.current, GOALS[1])
    # The next step's progress is measured to the new goal.
    _, reached, terminated = goals.score(np.array([2.0, 2.95, 0.0]), False)
    assert reached and terminated and goals.all_reached
    np.testing.assert_array_equal(goals.current, GOALS[1])  # the last goal stays current
    info = goals.info(False, True, 0.4, 1.5)
    assert info["is_success"] and info["goal_index"] == 2


def test_a_collision_on_a_goal_counts_only_as_a_collision() -> None:
    goals = GoalProgress(GOALS[:1], 0.1, WEIGHTS, np.array([1.0, 0.0, 0.0]))
    reward, reached, terminated = goals.score(np.array([2.0, 0.0, 0.0]), True)
    assert not reached and terminated and goals.collided and goals.index == 0
    assert reward == pytest.approx(2.0 * 1.0 - 0.5 - 7.0)
    assert goals.info(True, False, -0.01, 0.1)["cost"] == 1.0


def test_info_holds_fresh_python_scalars() -> None:
    info = progress().info(np.bool_(False), np.bool_(False), np.float64(0.25), np.float64(0.3))
    assert info == {
        "cost": 0.0,
        "collision": False,
        "goal_reached": False,
        "is_success": False,
        "goal_index": 0,
        "min_clearance": 0.25,
        "time": 0.3,
    }
    assert [type(value) for value in info.values()] == [float, bool, bool, bool, int, float, float]


def test_goals_are_read_only() -> None:
    goals = progress()
    with pytest.raises(ValueError, match="read-only"):
        goals.goals[0, 0] = 1.0
    assert math.isclose(goals.current[0], 2.0)
