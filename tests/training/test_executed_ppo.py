"""ExecutedActionPPO stores the filter's executed actions with their recomputed log-probs.

A toy env plays the filter: it reports ``filter_action_safe = (min(a0, 0), a1)`` (no
forward motion) next to ``filter_action_nominal = clip(a)``, like SafetyFilterWrapper.
"""

from __future__ import annotations

import csv
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv

from zcbf_gym.training.executed_ppo import ExecutedActionPPO, ExecutedActionRolloutBuffer

N_STEPS = 32


class NoForwardEnv(gym.Env):
    """Random observations; a 'filter' that zeroes positive first action components."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    def __init__(self, report: bool = True) -> None:
        self.report, self.t = report, 0

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple:
        super().reset(seed=seed)
        self.t = 0
        return self.observation_space.sample(), {}

    def step(self, action: np.ndarray) -> tuple:
        nominal = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)
        safe = nominal.copy()
        safe[0] = min(safe[0], 0.0)
        self.t += 1
        info: dict[str, Any] = {}
        if self.report:
            info = {"filter_action_nominal": nominal, "filter_action_safe": safe}
        reward = float(-safe[0])
        obs = self.np_random.uniform(-1, 1, 3).astype(np.float32)
        return obs, reward, False, self.t >= 10, info


def vec_env(report: bool = True) -> DummyVecEnv:
    venv = DummyVecEnv([lambda: NoForwardEnv(report), lambda: NoForwardEnv(report)])
    venv.seed(0)
    return venv


def collect(algorithm: type, venv: DummyVecEnv) -> PPO:
    model = algorithm("MlpPolicy", venv, n_steps=N_STEPS, batch_size=16, seed=0, device="cpu")
    _, callback = model._setup_learn(N_STEPS * venv.num_envs)
    assert model.collect_rollouts(model.env, callback, model.rollout_buffer, N_STEPS)
    return model


def buffered(model: PPO) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    buffer = model.rollout_buffer
    return (
        buffer.observations.reshape(-1, 3),
        buffer.actions.reshape(-1, 2),
        buffer.log_probs.reshape(-1),
    )


def test_plain_ppo_stores_the_sampled_actions() -> None:
    _, actions, _ = buffered(collect(PPO, vec_env()))
    assert np.mean(actions[:, 0] > 0.0) > 0.2  # what the 'filter' overrode is still there


def test_executed_actions_replace_the_overridden_samples() -> None:
    model = collect(ExecutedActionPPO, vec_env())
    buffer = model.rollout_buffer
    assert isinstance(buffer, ExecutedActionRolloutBuffer)
    observations, actions, log_probs = buffered(model)
    replaced = actions[:, 0] == 0.0  # a Gaussian sample is never exactly 0
    assert 0 < replaced.sum() == buffer.replaced == buffer.replaced_total
    assert np.all(actions[:, 0] <= 0.0)  # every stored action is one the env executed
    assert np.all(np.abs(actions[replaced]) <= 1.0)  # replaced ones are the clipped safe ones
    # Every stored log-prob is that of the stored action under the collecting policy.
    with th.no_grad():
        _, expected, _ = model.policy.evaluate_actions(
            th.as_tensor(observations), th.as_tensor(actions)
        )
    np.testing.assert_allclose(log_probs, expected.numpy(), rtol=1e-5, atol=1e-5)
    # Values depend on the state only: replacing actions leaves them alone.
    with th.no_grad():
        values = model.policy.predict_values(th.as_tensor(observations)).numpy().ravel()
    np.testing.assert_allclose(buffer.values.reshape(-1), values, rtol=1e-5, atol=1e-5)


def test_learning_logs_the_replaced_fraction_and_saves_a_plain_ppo(tmp_path) -> None:
    model = ExecutedActionPPO(
        "MlpPolicy", vec_env(), n_steps=N_STEPS, batch_size=16, n_epochs=1, seed=0, device="cpu"
    )
    model.set_logger(configure(str(tmp_path / "logs"), ["csv"]))
    model.learn(2 * N_STEPS * 2)
    with open(tmp_path / "logs" / "progress.csv") as table:
        rows = list(csv.DictReader(table))
    fractions = [float(row["rollout/executed_action_fraction"]) for row in rows]
    assert len(fractions) == 2 and all(0.2 < f < 1.0 for f in fractions)
    assert model.rollout_buffer.replaced_total > 0
    model.save(tmp_path / "executed.zip")
    plain = PPO.load(tmp_path / "executed.zip", device="cpu")
    assert type(plain.rollout_buffer) is not ExecutedActionRolloutBuffer
    observation = np.zeros((1, 3), dtype=np.float32)
    np.testing.assert_array_equal(
        plain.predict(observation, deterministic=True)[0],
        model.predict(observation, deterministic=True)[0],
    )
    reloaded = ExecutedActionPPO.load(tmp_path / "executed.zip", env=vec_env(), device="cpu")
    assert reloaded.rollout_buffer.policy is reloaded.policy


def test_missing_filter_info_is_an_error() -> None:
    with pytest.raises(RuntimeError, match="filter_action_safe"):
        collect(ExecutedActionPPO, vec_env(report=False))


def test_the_buffer_class_is_fixed() -> None:
    from stable_baselines3.common.buffers import RolloutBuffer

    with pytest.raises(ValueError, match="rollout_buffer_class"):
        ExecutedActionPPO("MlpPolicy", vec_env(), rollout_buffer_class=RolloutBuffer)
