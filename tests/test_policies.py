"""The built-in policies (SB3-style predict, robot-frame decoding, closed loop) and the lookup."""

from __future__ import annotations

import numpy as np
import pytest

from zcbf_gym.common import ROBOT_PRESETS, ObservationLayout, unicycle_step
from zcbf_gym.policies import (
    MODEL_POLICY_PREFIX,
    POLICIES,
    CLFPolicy,
    GoToGoalPolicy,
    MPCPolicy,
    make_policy,
    register_policy,
)

ROBOT = ROBOT_PRESETS["turtlebot3_burger"]
LAYOUT = ObservationLayout(num_beams=8, range_max=3.5, goal_range=5.0, v_max=0.22, w_max=2.84)
PLANNERS = [CLFPolicy, MPCPolicy]


def observe(pose: np.ndarray, goal: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    c, s = np.cos(pose[2]), np.sin(pose[2])
    d = goal - pose[:2]
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
    return LAYOUT.encode(np.full(8, 2.0), 0.12, local, velocity)


@pytest.mark.parametrize("policy_type", PLANNERS)
def test_predict_shapes_and_dtypes(policy_type) -> None:
    policy = policy_type(ROBOT, LAYOUT)
    obs = observe(np.zeros(3), np.array([1.0, 0.5]), np.zeros(2))
    action, state = policy.predict(obs)
    assert action.shape == (2,) and action.dtype == np.float32 and state is None
    assert np.all(np.abs(action) <= 1.0)
    batch = np.stack([observe(np.zeros(3), g, np.zeros(2)) for g in ([1, 0], [0, -1], [-2, 1])])
    actions, _ = policy.predict(batch, episode_start=np.array([True, False, True]))
    assert actions.shape == (3, 2) and actions.dtype == np.float32
    assert np.all(np.abs(actions) <= 1.0)
    with pytest.raises(ValueError, match="observation"):
        policy.predict(np.zeros(5))


@pytest.mark.parametrize("policy_type", PLANNERS)
def test_robot_frame_prediction_equals_world_frame_act(policy_type) -> None:
    pose, goal = np.array([0.4, -0.3, 2.2]), np.array([-0.5, 0.6])
    action, _ = policy_type(ROBOT, LAYOUT).predict(observe(pose, goal, np.zeros(2)))
    u_world = policy_type(ROBOT, LAYOUT).act(pose, goal)
    np.testing.assert_allclose(action, ROBOT.input_to_action(u_world), atol=1e-4)


@pytest.mark.parametrize("policy_type", PLANNERS)
def test_closed_loop_from_observations_reaches_goal(policy_type) -> None:
    policy = policy_type(ROBOT, LAYOUT)
    pose, goal, u = np.array([0.2, 0.1, -1.0]), np.array([1.0, 0.8]), np.zeros(2)
    for _ in range(150):
        action, _ = policy.predict(observe(pose, goal, u))
        u = ROBOT.action_to_input(action)
        pose = unicycle_step(pose, *u, 0.1)
    # The CLF drives the look-ahead point (L = 5 cm) onto the goal.
    assert np.hypot(*(pose[:2] - goal)) < 0.08


def test_episode_start_resets_the_mpc_warm_start() -> None:
    obs = observe(np.zeros(3), np.array([1.0, 1.0]), np.zeros(2))
    used = MPCPolicy(ROBOT, LAYOUT)
    for _ in range(3):
        used.predict(observe(np.zeros(3), np.array([-1.0, 0.3]), np.zeros(2)))
    fresh_action, _ = MPCPolicy(ROBOT, LAYOUT).predict(obs)
    reset_action, _ = used.predict(obs, episode_start=np.array([True]))
    np.testing.assert_allclose(reset_action, fresh_action, atol=1e-6)


class _Env:
    """The two attributes a policy factory reads of an env (``unwrapped`` is itself)."""

    robot, observation_layout = ROBOT, LAYOUT

    @property
    def unwrapped(self) -> _Env:
        return self


BUILT_IN = [("mpc", MPCPolicy), ("clf", CLFPolicy), ("go-to-goal", GoToGoalPolicy)]


@pytest.mark.parametrize(("name", "policy_type"), BUILT_IN)
def test_make_policy_builds_each_built_in_name_for_the_env(name, policy_type) -> None:
    policy = make_policy(name, _Env())
    assert isinstance(policy, policy_type)
    assert policy.robot is ROBOT and policy.layout is LAYOUT


def test_unknown_names_and_bad_registrations_are_refused(tmp_path) -> None:
    with pytest.raises(ValueError, match=r"unknown policy 'teleport'.*go-to-goal"):
        make_policy("teleport", _Env())
    with pytest.raises(ValueError, match="non-empty str"):
        register_policy("", lambda env: GoToGoalPolicy(ROBOT, LAYOUT))
    missing = tmp_path / "nope.zip"
    with pytest.raises(FileNotFoundError, match=r"nope\.zip"):
        make_policy(f"{MODEL_POLICY_PREFIX}{missing}", _Env())
    assert f"{MODEL_POLICY_PREFIX}{missing}" not in POLICIES


def test_a_registered_factory_is_built_by_name() -> None:
    built = GoToGoalPolicy(ROBOT, LAYOUT)
    register_policy("test-fixed", lambda env: built)
    try:
        assert make_policy("test-fixed", _Env()) is built
    finally:
        POLICIES.pop("test-fixed")
