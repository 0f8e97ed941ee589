"""NavigationViews: every read-only view of the env is available only after reset()."""

from __future__ import annotations

import numpy as np
import pytest

from zcbf_gym.envs.env_views import NavigationViews
from zcbf_gym.envs.navigation import NavigationEnv
from zcbf_gym.envs.scenario import Arena, Scenario

EPISODE_VIEWS = (
    "scan",
    "scan_stamp",
    "odometry_pose",
    "scenario",
    "goals",
    "goal_index",
    "current_goal",
    "sim_time",
)
SETTINGS = ("odometry_config", "robot", "control_period", "observation_layout",
            "lidar_config", "reward_config", "goal_tolerance")  # fmt: skip


def corridor() -> Scenario:
    return Scenario(Arena(0.0, -2.0, 10.0, 2.0), (), (1.0, 0.0, 0.0), ((2.0, 0.0), (3.0, 0.0)))


@pytest.mark.parametrize("name", EPISODE_VIEWS)
def test_episode_views_raise_before_reset_naming_themselves(name: str) -> None:
    with pytest.raises(RuntimeError, match=rf"NavigationEnv\.{name} is available after reset"):
        getattr(NavigationEnv(corridor()), name)


def test_ground_truth_raises_before_reset() -> None:
    with pytest.raises(RuntimeError, match="ground_truth"):
        NavigationEnv(corridor()).ground_truth()


def test_settings_are_readable_before_reset_and_views_after() -> None:
    env = NavigationEnv(corridor(), goal_tolerance=0.2, control_period=0.05)
    assert isinstance(env, NavigationViews)
    assert env.goal_tolerance == 0.2 and env.control_period == 0.05
    assert all(getattr(env, name) is not None for name in SETTINGS)
    env.reset(seed=0)
    assert env.sim_time == 0.0 and env.goal_index == 0
    np.testing.assert_array_equal(env.current_goal, (2.0, 0.0))
    # The ideal sensor takes every beam now: its stamp is the time of the scan.
    assert env.scan_stamp == env.sim_time
    env.step(np.zeros(2, dtype=np.float32))
    assert env.sim_time == pytest.approx(0.05)
