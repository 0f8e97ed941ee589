"""Train stable-baselines3 PPO on random navigation scenarios, with or without the filter.

``train(TrainConfig(filter_method="cbf-zone"), "runs/cbf")`` writes, in the output
directory: ``model.zip`` (the final model), ``training.json`` (the config, the final
counters of :class:`~zcbf_gym.training.callbacks.TrainingCounters` and the throughput),
``checkpoints/ppo_<steps>_steps.zip`` every ``checkpoint_freq`` env steps, and
``logs/`` with SB3's ``progress.csv`` and the TensorBoard event files
(``tensorboard --logdir <out>/logs``).
"""

from __future__ import annotations

import json
import logging
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import stable_baselines3
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

import zcbf_gym
from zcbf_gym.common.validation import check_instance
from zcbf_gym.envs.generator import GeneratorConfig, resolve_scenario
from zcbf_gym.plugins import loaded_plugins
from zcbf_gym.training.callbacks import SafetyMetricsCallback, TrainingCounters
from zcbf_gym.training.config import TrainConfig
from zcbf_gym.training.envs import make_training_env
from zcbf_gym.training.executed_ppo import ExecutedActionPPO

logger = logging.getLogger(__name__)

MODEL_FILE = "model.zip"
SUMMARY_FILE = "training.json"


@dataclass(frozen=True)
class TrainResult:
    """What :func:`train` produced.

    Attributes:
        model_path: the saved final model.
        summary_path: the JSON file with the config, counters and throughput.
        counters: the run's final counters.
        summary: the content of ``summary_path``.
    """

    model_path: Path
    summary_path: Path
    counters: TrainingCounters
    summary: dict[str, Any]


def make_training_vec_env(config: TrainConfig) -> VecEnv:
    """The vectorized training envs (``SubprocVecEnv`` when ``n_envs > 1`` for ``"auto"``).

    Env ``i`` is seeded with ``config.seed + i`` on its first reset and wrapped in SB3's
    ``Monitor`` (episode returns and lengths).
    """
    subproc = config.vec_env == "subproc" or (config.vec_env == "auto" and config.n_envs > 1)
    vec_env_kwargs = {"start_method": config.start_method} if subproc else None
    return make_vec_env(
        make_training_env,
        n_envs=config.n_envs,
        seed=config.seed,
        vec_env_cls=SubprocVecEnv if subproc else DummyVecEnv,
        vec_env_kwargs=vec_env_kwargs,
        env_kwargs={
            "filter_method": config.filter_method,
            "max_episode_steps": config.max_episode_steps,
            "generator": config.generator_settings(),
            "plugins": loaded_plugins(),  # subprocess workers need a plugin's methods too
        },
    )


def check_scenarios_fit(config: TrainConfig) -> None:
    """Draw one random scenario here, so a crowded config fails before the workers start.

    Raises:
        GenerationError: the obstacles do not fit the arena (its message says why).
    """
    resolve_scenario(GeneratorConfig(**config.generator_settings()), np.random.default_rng(0))


def build_model(config: TrainConfig, env: VecEnv) -> PPO:
    """PPO (or :class:`ExecutedActionPPO` for ``learn_from="executed"``) on ``env``."""
    algorithm = ExecutedActionPPO if config.learn_from == "executed" else PPO
    return algorithm(
        "MlpPolicy",
        env,
        learning_rate=config.learning_rate,
        n_steps=config.n_steps,
        batch_size=config.batch_size,
        n_epochs=config.n_epochs,
        gamma=config.gamma,
        gae_lambda=config.gae_lambda,
        clip_range=config.clip_range,
        ent_coef=config.ent_coef,
        seed=config.seed,
        device=config.device,
        verbose=0,
    )


def train(
    config: TrainConfig,
    out_dir: str | os.PathLike,
    verbose: bool = False,
    callbacks: Sequence[BaseCallback] = (),
) -> TrainResult:
    """Train PPO as ``config`` says and save everything in ``out_dir`` (created).

    Raises :class:`~zcbf_gym.envs.generator.GenerationError` up front when the random
    scenarios cannot be drawn (too many obstacles for the arena). Torch is limited to
    ``config.torch_threads`` threads during the run (restored after).

    Args:
        config: the run's settings.
        out_dir: output directory (see the module docstring for its files).
        verbose: also print SB3's log table to stdout.
        callbacks: further SB3 callbacks, run after the built-in ones (e.g. a benchmark's
            timers; ``self.training_env`` is the vectorized env).
    """
    check_instance("", "config", config, TrainConfig)
    check_scenarios_fit(config)
    if config.tensorboard:
        _require_tensorboard()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    previous_threads = torch.get_num_threads()
    torch.set_num_threads(config.torch_threads)
    env = make_training_vec_env(config)
    try:
        model = build_model(config, env)
        formats = ["csv", *(["tensorboard"] if config.tensorboard else [])]
        model.set_logger(configure(str(out / "logs"), [*formats, *(["stdout"] if verbose else [])]))
        metrics = SafetyMetricsCallback()
        start = time.perf_counter()
        model.learn(
            config.total_timesteps,
            callback=CallbackList([*_callbacks(config, out, metrics), *callbacks]),
            progress_bar=config.progress_bar,
        )
        wall_time = time.perf_counter() - start
        model_path = out / MODEL_FILE
        model.save(model_path)
    finally:
        env.close()
        torch.set_num_threads(previous_threads)
    summary = _summary(config, model, metrics.counters, wall_time)
    summary_path = out / SUMMARY_FILE
    summary_path.write_text(json.dumps(summary, indent=2) + "\n")
    logger.info("saved %s and %s", model_path, summary_path)
    return TrainResult(model_path, summary_path, metrics.counters, summary)


def _require_tensorboard() -> None:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        raise ImportError(
            "TrainConfig.tensorboard=True needs the tensorboard package "
            "(pip install 'zcbf_gym[rl]'), or train with tensorboard=False (--no-tensorboard)"
        ) from None


def _callbacks(config: TrainConfig, out: Path, metrics: BaseCallback) -> list[BaseCallback]:
    callbacks = [metrics]
    if config.checkpoint_freq:
        # CheckpointCallback counts calls, one per vectorized step of n_envs env steps.
        callbacks.append(
            CheckpointCallback(
                save_freq=max(1, config.checkpoint_freq // config.n_envs),
                save_path=str(out / "checkpoints"),
                name_prefix="ppo",
            )
        )
    return callbacks


def _summary(
    config: TrainConfig, model: PPO, counters: TrainingCounters, wall_time: float
) -> dict[str, Any]:
    replaced = getattr(model.rollout_buffer, "replaced_total", None)
    return {
        "config": config.to_dict(),
        "timesteps": int(model.num_timesteps),
        "counters": counters.to_dict(),
        "executed_action_replacements": replaced,
        "throughput": {
            "wall_time_s": wall_time,
            "steps_per_s": model.num_timesteps / wall_time if wall_time > 0 else None,
            "median_collection_steps_per_s": counters.to_dict()["median_rollout_fps"],
        },
        "model": MODEL_FILE,
        "versions": {
            "zcbf_gym": zcbf_gym.__version__,
            "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__,
        },
    }
