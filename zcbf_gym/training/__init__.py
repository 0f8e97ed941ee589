"""Safe RL: stable-baselines3 PPO on the navigation env, with or without the safety filter.

Needs the ``rl`` extra (``pip install 'zcbf_gym[rl]'``). ``zcbf-gym train`` and
``zcbf-gym enjoy`` are the command-line front ends; see ``docs/training.md``.
"""

from zcbf_gym.training.callbacks import SafetyMetricsCallback, TrainingCounters
from zcbf_gym.training.config import LEARN_FROM, TrainConfig
from zcbf_gym.training.envs import CollisionKindWrapper, make_training_env, nearest_obstacle_kind
from zcbf_gym.training.executed_ppo import ExecutedActionPPO, ExecutedActionRolloutBuffer
from zcbf_gym.training.policy import SB3Policy, load_model_policy, trained_filter_method
from zcbf_gym.training.trainer import TrainResult, build_model, make_training_vec_env, train

__all__ = [
    "LEARN_FROM",
    "CollisionKindWrapper",
    "ExecutedActionPPO",
    "ExecutedActionRolloutBuffer",
    "SB3Policy",
    "SafetyMetricsCallback",
    "TrainConfig",
    "TrainResult",
    "TrainingCounters",
    "build_model",
    "load_model_policy",
    "make_training_env",
    "make_training_vec_env",
    "nearest_obstacle_kind",
    "train",
    "trained_filter_method",
]
