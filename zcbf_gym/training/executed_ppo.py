"""PPO that learns from the safety filter's executed actions instead of its own samples.

Stock PPO stores the action the policy sampled. With ``learn_from="executed"`` (see
:class:`~zcbf_gym.training.config.TrainConfig` for the trade-off) the rollout buffer must
instead hold the action the env actually executed, ``info["filter_action_safe"]``, with
its log-probability under the policy that collected the rollout, so that PPO's ratio
``pi_new(a) / pi_old(a)`` refers to the same action. Two small pieces do that without
copying SB3's rollout loop:

- :class:`ExecutedActionTap`, a ``VecEnvWrapper`` around the training env for the
  duration of a rollout, hands each step's executed actions to the buffer;
- :class:`ExecutedActionRolloutBuffer` replaces, in ``add``, the sampled actions that the
  filter changed by the executed ones and recomputes their log-probabilities.

SB3's loop calls ``env.step`` and then ``rollout_buffer.add`` once per step, so each
``add`` consumes exactly the actions staged by the step before it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

#: Executed and sampled actions closer than this (normalized units) count as the same;
#: the wrapper reports float32 actions, so exact equality would flag rounding.
REPLACEMENT_TOLERANCE = 1e-6


class ExecutedActionRolloutBuffer(RolloutBuffer):
    """A ``RolloutBuffer`` that stores the executed action where the filter changed it.

    Attributes:
        policy: the policy whose log-probabilities are recomputed (set by
            :class:`ExecutedActionPPO`).
        replaced: sampled actions replaced since the last :meth:`reset` (one per env step
            on which the filter changed the action).
        replaced_total: the same over the buffer's lifetime.
    """

    policy: ActorCriticPolicy | None = None

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._staged: np.ndarray | None = None
        self._staged_mask: np.ndarray | None = None
        self.replaced = 0
        self.replaced_total = 0

    def reset(self) -> None:
        super().reset()
        self._staged = self._staged_mask = None
        self.replaced = 0

    def stage_executed(self, infos: list[dict[str, Any]]) -> None:
        """Remember the executed actions of the step just taken (from the filter's info)."""
        try:
            safe = np.stack([np.asarray(i["filter_action_safe"], np.float32) for i in infos])
            nominal = np.stack([np.asarray(i["filter_action_nominal"], np.float32) for i in infos])
        except KeyError:
            raise RuntimeError(
                "learn_from='executed' needs the SafetyFilterWrapper's info keys "
                "'filter_action_safe' and 'filter_action_nominal' on every step"
            ) from None
        self._staged = safe.reshape(self.n_envs, self.action_dim)
        changed = np.abs(safe - nominal) > REPLACEMENT_TOLERANCE
        self._staged_mask = changed.reshape(self.n_envs, -1).any(axis=1)

    def add(
        self,
        obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        episode_start: np.ndarray,
        value: th.Tensor,
        log_prob: th.Tensor,
    ) -> None:
        if self._staged is None or self._staged_mask is None:
            raise RuntimeError("ExecutedActionRolloutBuffer.add before stage_executed")
        mask = self._staged_mask
        if mask.any():
            action, log_prob = self._replace(obs, action, log_prob, mask)
        self._staged = self._staged_mask = None
        super().add(obs, action, reward, episode_start, value, log_prob)

    def _replace(
        self, obs: np.ndarray, action: np.ndarray, log_prob: th.Tensor, mask: np.ndarray
    ) -> tuple[np.ndarray, th.Tensor]:
        if self.policy is None:
            raise RuntimeError("ExecutedActionRolloutBuffer.policy is not set")
        assert self._staged is not None
        action = np.array(action, dtype=np.float32).reshape(self.n_envs, self.action_dim)
        action[mask] = self._staged[mask]
        with th.no_grad():
            obs_tensor, _ = self.policy.obs_to_tensor(obs)
            distribution = self.policy.get_distribution(obs_tensor)
            recomputed = distribution.log_prob(th.as_tensor(action, device=self.device))
        mask_tensor = th.as_tensor(mask, device=log_prob.device)
        log_prob = th.where(mask_tensor, recomputed.to(log_prob.device), log_prob)
        replaced = int(mask.sum())
        self.replaced += replaced
        self.replaced_total += replaced
        return action, log_prob


class ExecutedActionTap(VecEnvWrapper):
    """Pass every step's ``infos`` to an :class:`ExecutedActionRolloutBuffer`."""

    def __init__(self, venv: VecEnv, buffer: ExecutedActionRolloutBuffer) -> None:
        super().__init__(venv)
        self.buffer = buffer

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> Any:
        observations, rewards, dones, infos = self.venv.step_wait()
        self.buffer.stage_executed(infos)
        return observations, rewards, dones, infos


class ExecutedActionPPO(PPO):
    """PPO whose rollout buffer holds the filter's executed actions (see the module doc).

    Takes PPO's arguments; ``rollout_buffer_class`` is fixed. After each rollout it logs
    ``rollout/executed_action_fraction``, the fraction of steps whose action was replaced.
    """

    rollout_buffer: ExecutedActionRolloutBuffer

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        if kwargs.get("rollout_buffer_class") not in (None, ExecutedActionRolloutBuffer):
            raise ValueError("ExecutedActionPPO sets its own rollout_buffer_class")
        kwargs["rollout_buffer_class"] = ExecutedActionRolloutBuffer
        self._tap: ExecutedActionTap | None = None
        super().__init__(*args, **kwargs)

    def _setup_model(self) -> None:
        self.rollout_buffer_class = ExecutedActionRolloutBuffer
        super()._setup_model()
        self.rollout_buffer.policy = self.policy

    def _excluded_save_params(self) -> list[str]:
        # A saved model is an ordinary PPO policy: PPO.load must not need the buffer class.
        return [*super()._excluded_save_params(), "rollout_buffer_class", "_tap"]

    def collect_rollouts(
        self,
        env: VecEnv,
        callback: BaseCallback,
        rollout_buffer: RolloutBuffer,
        n_rollout_steps: int,
    ) -> bool:
        if not isinstance(rollout_buffer, ExecutedActionRolloutBuffer):
            raise TypeError("ExecutedActionPPO needs an ExecutedActionRolloutBuffer")
        if self._tap is None or self._tap.venv is not env or self._tap.buffer is not rollout_buffer:
            self._tap = ExecutedActionTap(env, rollout_buffer)
        done = super().collect_rollouts(self._tap, callback, rollout_buffer, n_rollout_steps)
        steps = rollout_buffer.pos * rollout_buffer.n_envs
        if steps:
            self.logger.record("rollout/executed_action_fraction", rollout_buffer.replaced / steps)
        return done
