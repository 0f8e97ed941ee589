"""Saved stable-baselines3 models as evaluation policies, next to the built-in ones.

``register_model_policy("runs/ppo/model.zip")`` makes the model selectable by the name it
returns (``"ppo:runs/ppo/model.zip"``) in :data:`zcbf_gym.evaluation.POLICIES`, so
``make_policy(name, env)`` and ``run_episode`` treat it like ``mpc`` or ``go-to-goal``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from zcbf_gym.evaluation.policies import MODEL_POLICY_PREFIX

__all__ = ["MODEL_POLICY_PREFIX", "SB3Policy", "load_model_policy", "register_model_policy",
           "trained_filter_method"]  # fmt: skip


class SB3Policy:
    """A loaded SB3 model behind the :class:`~zcbf_gym.evaluation.policies.Policy` interface.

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


def register_model_policy(path: str | os.PathLike, name: str | None = None) -> str:
    """Register the saved model at ``path`` in ``POLICIES``; returns its policy name.

    The model is loaded when the policy is built (``make_policy(name, env)``), against
    that env's spaces. ``name`` defaults to ``"ppo:" + path``.
    """
    from zcbf_gym.evaluation import register_policy

    file = Path(path)
    if not file.is_file():
        raise FileNotFoundError(f"model file {str(file)!r} does not exist")
    policy_name = name if name is not None else f"{MODEL_POLICY_PREFIX}{file}"
    register_policy(policy_name, lambda env: load_model_policy(file, env))
    return policy_name


def trained_filter_method(model_path: str | os.PathLike) -> str | None:
    """The ``filter_method`` a model was trained with, from the run's ``training.json``.

    Looks next to the model and one level up (checkpoints live in ``<run>/checkpoints``);
    ``None`` when neither holds a readable summary.
    """
    import json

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
