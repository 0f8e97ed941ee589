"""Named policies for the command line and the evaluation scripts.

Every policy has the stable-baselines3 interface ``predict(observation) -> (action,
state)`` with normalized actions in ``[-1, 1]^2``, so built-in controllers and trained
models are driven the same way. A factory builds one for a given env.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from zcbf_gym.common.observation import ObservationLayout
from zcbf_gym.common.robot_spec import RobotSpec
from zcbf_gym.common.validation import check_str


class Policy(Protocol):
    """What the episode runner needs of a policy (stable-baselines3 compatible)."""

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None
    ) -> tuple[np.ndarray, Any]: ...


PolicyFactory = Callable[[gym.Env], Policy]
#: Prefix of the policy names of saved models (``"ppo:runs/ppo/model.zip"``); see
#: :func:`zcbf_gym.training.policy.register_model_policy`.
MODEL_POLICY_PREFIX = "ppo:"


class GoToGoalPolicy:
    """Turn toward the current goal and drive at it, slowing down when pointing away.

    ``w = clip(2 * heading_error)``, ``v = v_max * max(cos(heading_error), 0)``, reduced
    within 0.3 m of the goal. Obstacle-blind: a baseline to show what the filter adds.
    """

    def __init__(self, robot: RobotSpec, layout: ObservationLayout) -> None:
        self.robot, self.layout = robot, layout

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None
    ) -> tuple[np.ndarray, Any]:
        dx, dy = self.layout.decode_goal(np.asarray(observation))
        heading_error = math.atan2(dy, dx)
        distance = math.hypot(dx, dy)
        w = float(np.clip(2.0 * heading_error, -self.robot.w_max, self.robot.w_max))
        v = self.robot.v_max * max(math.cos(heading_error), 0.0) * min(1.0, distance / 0.3)
        return self.robot.input_to_action(np.array([v, w])).astype(np.float32), state


def _mpc(env: gym.Env) -> Policy:
    from zcbf_gym.control.policies import MPCPolicy

    return MPCPolicy(env.unwrapped.robot, env.unwrapped.observation_layout)


def _clf(env: gym.Env) -> Policy:
    from zcbf_gym.control.policies import CLFPolicy

    return CLFPolicy(env.unwrapped.robot, env.unwrapped.observation_layout)


def _go_to_goal(env: gym.Env) -> Policy:
    return GoToGoalPolicy(env.unwrapped.robot, env.unwrapped.observation_layout)


POLICIES: dict[str, PolicyFactory] = {"mpc": _mpc, "clf": _clf, "go-to-goal": _go_to_goal}


def register_policy(name: str, factory: PolicyFactory) -> None:
    """Make ``factory(env) -> policy`` selectable by ``name`` (e.g. ``--policy NAME``)."""
    check_str("", "policy name", name, empty=False)
    POLICIES[name] = factory


def make_policy(name: str, env: gym.Env) -> Policy:
    """Build the policy called ``name`` for ``env``.

    ``"ppo:<model.zip>"`` names not registered yet (a fresh worker process) are registered
    on first use, so jobs may name saved models; that needs the ``rl`` extra.
    """
    if name.startswith(MODEL_POLICY_PREFIX) and name not in POLICIES:
        from zcbf_gym.training.policy import register_model_policy

        register_model_policy(name[len(MODEL_POLICY_PREFIX) :], name=name)
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; known: {sorted(POLICIES)}")
    return POLICIES[name](env)
