"""Nominal goal-seeking policies with the stable-baselines3 ``predict`` interface.

Both read only the observation's goal (and last-velocity) fields through
:class:`~zcbf_gym.common.ObservationLayout` and plan in the ROBOT frame, where the robot sits
at ``(0, 0, 0)`` and the goal is the decoded ``(dx, dy)``: no simulator access, so the same
policy runs on a real robot. They ignore the scan (no obstacle avoidance: that is the safety
filter's job) and return normalized float32 actions in ``[-1, 1]^2``
(``RobotSpec.input_to_action``).
"""

from __future__ import annotations

import numpy as np

from zcbf_gym.common.observation import ObservationLayout
from zcbf_gym.common.robot_spec import RobotSpec
from zcbf_gym.control.clf import CLFConfig, CLFController
from zcbf_gym.control.mpc import MPCConfig, NominalMPC

_ORIGIN = np.zeros(3)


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
