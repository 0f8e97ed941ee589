"""The NMPC-CBF baseline in the env: :class:`LearnedCBFFilter` as a gymnasium wrapper."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from zcbf_gym.control.learned_cbf import LearnedCBFConfig, LearnedCBFFilter, LearnedCBFStep

_MODES = {"nmpc": "backup", "qp": "exploration"}


class LearnedCBFWrapper(gym.Wrapper):
    """Filter the policy's action with the online-learned CBF (the NMPC-CBF baseline).

    Like :class:`~zcbf_gym.wrappers.SafetyFilterWrapper` it sees only the scan and the
    odometry pose, and it adds the same flat ``info`` keys, so the episode recorder treats
    both alike: ``filter_mode`` is ``"backup"`` when the learned-barrier NMPC acted (it
    plans toward the env's current goal, as the original NMPC-CBF does), ``"exploration"``
    when the CBF-QP changed the action and ``"goal-seeking"`` when it did not;
    ``filter_h_min`` is the learned ``h`` [m];
    ``filter_solve_time`` counts learning + QP [s]; ``filter_n_active``/``filter_n_tracks``
    are 1 (one learned barrier). :attr:`last_diagnostics` is the last
    :class:`~zcbf_gym.control.learned_cbf.LearnedCBFStep`.

    Args:
        env: a zcbf_gym navigation env (possibly wrapped).
        config: learner and QP parameters.
    """

    def __init__(self, env: gym.Env, config: LearnedCBFConfig | None = None) -> None:
        super().__init__(env)
        self._robot = env.unwrapped.robot
        self.method = "nmpc-cbf"
        self.learned_filter = LearnedCBFFilter(self._robot, config)
        self.last_diagnostics: LearnedCBFStep | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        observation, info = self.env.reset(seed=seed, options=options)
        self.learned_filter.reset()
        self.last_diagnostics = None
        return observation, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        nominal_action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        if nominal_action.shape != (2,) or not np.all(np.isfinite(nominal_action)):
            raise ValueError(f"action must be a finite array of shape (2,), got {action!r}")
        base = self.env.unwrapped
        u_nom = self._robot.action_to_input(nominal_action)
        step = self.learned_filter.filter(u_nom, base.scan, base.odometry_pose, base.current_goal)
        self.last_diagnostics = step
        safe_action = self._robot.input_to_action(step.u_safe)
        observation, reward, terminated, truncated, info = self.env.step(safe_action)
        info.update(
            filter_mode=_MODES[step.mode]
            if step.mode == "nmpc" or step.intervened
            else "goal-seeking",
            filter_n_active=1,
            filter_n_tracks=1,
            filter_intervened=step.intervened,
            filter_action_nominal=nominal_action.astype(np.float32),
            filter_action_safe=np.asarray(safe_action, dtype=np.float32),
            filter_h_min=step.h,
            filter_status=step.status,
            filter_solve_time=step.solve_time,
        )
        return observation, reward, terminated, truncated, info
