"""Saved stable-baselines3 models as policies: the loader behind ``"ppo:<model.zip>"``.

The name lookup is :mod:`zcbf_gym.policies`: ``register_model_policy("runs/ppo/model.zip")``
there makes the model selectable by the name it returns (``"ppo:runs/ppo/model.zip"``), and
``make_policy(name, env)`` calls :func:`load_model_policy` here, so ``run_episode`` treats
it like ``mpc`` or ``go-to-goal``. This module needs the ``rl`` extra (stable-baselines3).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

__all__ = ["SB3Policy", "load_model_policy", "trained_filter_method"]


class SB3Policy:
    """A loaded SB3 model behind the :class:`~zcbf_gym.policies.Policy` interface.

    Args:
        model: any SB3 algorithm (``PPO``, ...) with ``predict``.
        deterministic: act with the distribution's mode (the usual choice for evaluation)
            instead of sampling.
    """

    def __init__(self, model: Any, deterministic: bool = True) -> None:
        self.model, self.deterministic = model, bool(deterministic)

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None
    ) -> tuple[np.ndarray, Any]:
        action, state = self.model.predict(
            observation, state=state, episode_start=episode_start, deterministic=self.deterministic
        )
        return np.asarray(action, dtype=np.float32), state


def load_model_policy(
    path: str | os.PathLike, env: gym.Env | None = None, deterministic: bool = True
) -> SB3Policy:
    """Load a PPO model saved by ``zcbf-gym train`` (or any SB3 PPO ``.zip``) as a policy.

    Args:
        path: the ``.zip`` file.
        env: when given, its observation and action spaces must match the model's.
        deterministic: see :class:`SB3Policy`.

    Raises:
        FileNotFoundError: no file at ``path``.
        ValueError: the model's spaces do not match ``env``'s.
    """
    from stable_baselines3 import PPO

    file = Path(path)
    if not file.is_file():
        raise FileNotFoundError(f"model file {str(file)!r} does not exist")
    model = PPO.load(file, device="cpu")
    if env is not None:
        for name in ("observation_space", "action_space"):
            expected, got = getattr(model, name), getattr(env, name)
            if expected.shape != got.shape:
                raise ValueError(
                    f"model {str(file)!r} has {name} shape {expected.shape}, "
                    f"the env has {got.shape}"
                )
    return SB3Policy(model, deterministic)


def trained_filter_method(model_path: str | os.PathLike) -> str | None:
    """The ``filter_method`` a model was trained with, from the run's ``training.json``.

    Looks next to the model and one level up (checkpoints live in ``<run>/checkpoints``);
    ``None`` when neither holds a readable summary.
    """
    model = Path(model_path)
    for folder in (model.parent, model.parent.parent):
        summary = folder / "training.json"
        try:
            method = json.loads(summary.read_text())["config"]["filter_method"]
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if isinstance(method, str):
            return method
    return None
