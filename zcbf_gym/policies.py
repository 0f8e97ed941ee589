"""Every built-in policy and the one lookup of policies by name.

A policy has the stable-baselines3 interface ``predict(observation) -> (action, state)``
with normalized actions in ``[-1, 1]^2`` (``RobotSpec.input_to_action``), so built-in
controllers and trained models are driven the same way. The built-in ones read only the
observation's goal (and last-velocity) fields through
:class:`~zcbf_gym.common.ObservationLayout` and plan in the ROBOT frame, where the robot
sits at ``(0, 0, 0)`` and the goal is the decoded ``(dx, dy)``: no simulator access, so
the same policy runs on a real robot. They ignore the scan (no obstacle avoidance: that
is the safety filter's job):

- :class:`MPCPolicy`: the CasADi :class:`~zcbf_gym.control.mpc.NominalMPC` (the paper's
  u_nom), name ``"mpc"``;
- :class:`CLFPolicy`: the pure CLF-QP, name ``"clf"``;
- :class:`GoToGoalPolicy`: turn toward the goal and drive, name ``"go-to-goal"``.

:data:`POLICIES` maps a name to a factory ``factory(env) -> policy`` that reads the env's
``unwrapped.robot`` and ``unwrapped.observation_layout``; :func:`make_policy` builds one.
A saved PPO model is the name ``"ppo:<model.zip>"`` (:func:`register_model_policy`, or
on first use in :func:`make_policy`); loading it needs the ``rl`` extra, so
:mod:`zcbf_gym.training.policy` is imported only when such a policy is built. Nothing
here imports gymnasium, pymunk or stable-baselines3.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from zcbf_gym.common.observation import ObservationLayout
from zcbf_gym.common.robot_spec import RobotSpec
from zcbf_gym.common.validation import check_str
from zcbf_gym.control.clf import CLFConfig, CLFController
from zcbf_gym.control.mpc import MPCConfig, NominalMPC

if TYPE_CHECKING:
    import gymnasium as gym

__all__ = [
    "MODEL_POLICY_PREFIX",
    "POLICIES",
    "CLFPolicy",
    "GoToGoalPolicy",
    "MPCPolicy",
    "Policy",
    "PolicyFactory",
    "make_policy",
    "register_model_policy",
    "register_policy",
]

_ORIGIN = np.zeros(3)


class Policy(Protocol):
    """What the episode runner needs of a policy (stable-baselines3 compatible)."""

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None
    ) -> tuple[np.ndarray, Any]: ...


PolicyFactory = Callable[["gym.Env"], Policy]
#: Prefix of the policy names of saved models (``"ppo:runs/ppo/model.zip"``).
MODEL_POLICY_PREFIX = "ppo:"


class _GoalPolicy:
    """Shared ``predict`` plumbing: decode, plan per observation row, encode actions."""

    def __init__(self, robot: RobotSpec, layout: ObservationLayout) -> None:
        self.robot, self.layout = robot, layout

    def _solve(
        self, index: int, pose: np.ndarray, goal: np.ndarray, u_previous: np.ndarray | None
    ) -> np.ndarray:
        """Physical ``(v, w)`` of the controller of batch row ``index`` from ``pose``."""
        raise NotImplementedError

    def _plan(self, index: int, goal: np.ndarray, u_previous: np.ndarray) -> np.ndarray:
        return self._solve(index, _ORIGIN, goal, u_previous)

    def act(self, pose: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Physical ``(v, w)`` for a world-frame ``pose`` (x, y, theta) and ``goal`` (x, y)."""
        return self._solve(0, pose, goal, None)

    def _reset_row(self, index: int) -> None:
        """Forget any per-environment memory (warm starts) of batch row ``index``."""

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """Actions for one observation ``(obs_dim,)`` or a batch ``(n, obs_dim)``.

        Args:
            observation: observation(s) laid out by ``layout``.
            state: recurrent state; unused and returned unchanged (SB3 compatibility).
            episode_start: ``(n,)`` flags; True resets that row's warm start.
            deterministic: unused (the policies are deterministic).

        Returns:
            ``(actions, state)``: float32 actions of shape ``(2,)`` or ``(n, 2)``.
        """
        obs = np.asarray(observation)
        single = obs.ndim == 1
        batch = obs[None] if single else obs
        if batch.ndim != 2 or batch.shape[1] != self.layout.size:
            raise ValueError(
                f"observation must have shape ({self.layout.size},) or (n, {self.layout.size}),"
                f" got {obs.shape}"
            )
        goals = self.layout.decode_goal(batch)
        velocities = self.layout.decode_velocity(batch)
        if episode_start is not None:
            for index in np.flatnonzero(np.asarray(episode_start, dtype=bool).reshape(-1)):
                self._reset_row(int(index))
        inputs = np.array([self._plan(i, goals[i], velocities[i]) for i in range(len(batch))])
        actions = self.robot.input_to_action(inputs).astype(np.float32)
        return (actions[0] if single else actions), state


class MPCPolicy(_GoalPolicy):
    """The CasADi :class:`NominalMPC` (the paper's u_nom) as a policy.

    One warm-started MPC per batch row (one per vectorized environment), created on first
    use. The observation's last velocity feeds the input-rate cost.

    Args:
        robot: input limits.
        layout: observation layout of the env.
        config: MPC parameters; defaults to ``MPCConfig()``.
    """

    def __init__(
        self, robot: RobotSpec, layout: ObservationLayout, config: MPCConfig | None = None
    ) -> None:
        super().__init__(robot, layout)
        self.config = MPCConfig() if config is None else config
        self._controllers: list[NominalMPC] = []

    def _controller(self, index: int) -> NominalMPC:
        while len(self._controllers) <= index:
            self._controllers.append(NominalMPC(self.robot, self.config))
        return self._controllers[index]

    def _solve(
        self, index: int, pose: np.ndarray, goal: np.ndarray, u_previous: np.ndarray | None
    ) -> np.ndarray:
        return self._controller(index).solve(pose, goal, u_previous).u

    def _reset_row(self, index: int) -> None:
        if index < len(self._controllers):
            self._controllers[index].reset()


class CLFPolicy(_GoalPolicy):
    """The pure CLF-QP (:class:`CLFController`, paper eq. 6 without the CBF row) as a policy.

    Args:
        robot: input limits.
        layout: observation layout of the env.
        config: CLF parameters; defaults to ``CLFConfig()``.
    """

    def __init__(
        self, robot: RobotSpec, layout: ObservationLayout, config: CLFConfig | None = None
    ) -> None:
        super().__init__(robot, layout)
        self.config = CLFConfig() if config is None else config
        self._controller = CLFController(robot, self.config)

    def _solve(
        self, index: int, pose: np.ndarray, goal: np.ndarray, u_previous: np.ndarray | None
    ) -> np.ndarray:
        return self._controller.solve(pose, goal).u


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
    return MPCPolicy(env.unwrapped.robot, env.unwrapped.observation_layout)


def _clf(env: gym.Env) -> Policy:
    return CLFPolicy(env.unwrapped.robot, env.unwrapped.observation_layout)


def _go_to_goal(env: gym.Env) -> Policy:
    return GoToGoalPolicy(env.unwrapped.robot, env.unwrapped.observation_layout)


POLICIES: dict[str, PolicyFactory] = {"mpc": _mpc, "clf": _clf, "go-to-goal": _go_to_goal}


def register_policy(name: str, factory: PolicyFactory) -> None:
    """Make ``factory(env) -> policy`` selectable by ``name`` (e.g. ``--policy NAME``)."""
    check_str("", "policy name", name, empty=False)
    POLICIES[name] = factory


def register_model_policy(path: str | os.PathLike, name: str | None = None) -> str:
    """Register the saved PPO model at ``path`` in :data:`POLICIES`; returns its name.

    The model is loaded when the policy is built (``make_policy(name, env)``), against
    that env's spaces (:func:`zcbf_gym.training.policy.load_model_policy`). ``name``
    defaults to ``"ppo:" + path``.

    Raises:
        FileNotFoundError: no file at ``path``.
    """
    file = Path(path)
    if not file.is_file():
        raise FileNotFoundError(f"model file {str(file)!r} does not exist")
    policy_name = name if name is not None else f"{MODEL_POLICY_PREFIX}{file}"
    register_policy(policy_name, lambda env: _load_model(file, env))
    return policy_name


def _load_model(file: Path, env: gym.Env) -> Policy:
    # Imported here: stable-baselines3 and torch are the optional ``rl`` extra, and the
    # built-in policies must not need them.
    from zcbf_gym.training.policy import load_model_policy

    return load_model_policy(file, env)


def make_policy(name: str, env: gym.Env) -> Policy:
    """Build the policy called ``name`` for ``env``.

    ``"ppo:<model.zip>"`` names not registered yet (a fresh worker process) are registered
    on first use, so jobs may name saved models; building them needs the ``rl`` extra.
    """
    if name.startswith(MODEL_POLICY_PREFIX) and name not in POLICIES:
        register_model_policy(name[len(MODEL_POLICY_PREFIX) :], name=name)
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; known: {sorted(POLICIES)}")
    return POLICIES[name](env)
