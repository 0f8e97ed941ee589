"""TrainConfig: defaults, JSON round trip, and validation messages that name the field."""

from __future__ import annotations

import json

import pytest

from zcbf_gym.control.methods import filter_method_names
from zcbf_gym.training.config import LEARN_FROM, TrainConfig


def test_defaults_are_valid_and_round_trip_through_json() -> None:
    config = TrainConfig()
    assert config.filter_method == "cbf-zone" and config.learn_from == "policy"
    data = json.loads(json.dumps(config.to_dict()))
    assert TrainConfig.from_dict(data) == config
    assert config.generator_settings() == {
        "n_static": 10,
        "n_dynamic": 2,
        "arena_size": (10.0, 10.0),
    }


def test_every_filter_and_learning_mode_is_accepted() -> None:
    # "none" trains without the wrapper; every other name is a SafetyFilterWrapper method.
    assert {"none", "cbf-zone", "cbf-all", "mpc-zone", "mpc-all"} <= set(filter_method_names())
    for method in filter_method_names():
        assert TrainConfig(filter_method=method).filter_method == method
    for mode in LEARN_FROM:
        assert TrainConfig(learn_from=mode).learn_from == mode


def test_config_is_frozen() -> None:
    with pytest.raises(AttributeError):
        TrainConfig().seed = 3  # type: ignore[misc]


@pytest.mark.parametrize(
    ("fields", "error", "match"),
    [
        ({"filter_method": "cbf"}, ValueError, "TrainConfig.filter_method must be one of"),
        ({"learn_from": "safe"}, ValueError, "TrainConfig.learn_from must be one of"),
        ({"filter_method": "none", "learn_from": "executed"}, ValueError, "learn_from="),
        ({"total_timesteps": 0}, ValueError, "TrainConfig.total_timesteps must be an int >= 1"),
        ({"n_envs": 0}, ValueError, "TrainConfig.n_envs must be an int >= 1"),
        ({"n_envs": 2.0}, TypeError, "TrainConfig.n_envs must be an int"),
        ({"seed": -1}, ValueError, "TrainConfig.seed must be an int >= 0"),
        ({"n_static": -1}, ValueError, "TrainConfig.n_static"),
        ({"max_episode_steps": 0}, ValueError, "TrainConfig.max_episode_steps"),
        ({"n_steps": 1, "n_envs": 1}, ValueError, r"TrainConfig.n_steps \* n_envs"),
        ({"batch_size": 1}, ValueError, "TrainConfig.batch_size must be an int >= 2"),
        ({"batch_size": 65, "n_steps": 32}, ValueError, r"batch_size must be in .* = \[2, 64\]"),
        ({"learning_rate": 0.0}, ValueError, "TrainConfig.learning_rate must be a real number > 0"),
        ({"gamma": 1.5}, ValueError, r"TrainConfig.gamma must be a real number in \(0.0, 1.0\]"),
        ({"gae_lambda": -0.1}, ValueError, "TrainConfig.gae_lambda"),
        ({"clip_range": float("nan")}, ValueError, "TrainConfig.clip_range"),
        ({"ent_coef": True}, TypeError, "TrainConfig.ent_coef must be a real number >= 0"),
        ({"checkpoint_freq": -5}, ValueError, "TrainConfig.checkpoint_freq must be an int >= 0"),
        ({"vec_env": "ray"}, ValueError, "TrainConfig.vec_env"),
        ({"start_method": "thread"}, ValueError, "TrainConfig.start_method"),
        ({"tensorboard": 1}, TypeError, "TrainConfig.tensorboard must be a bool"),
        ({"torch_threads": 0}, ValueError, "TrainConfig.torch_threads"),
        ({"device": ""}, ValueError, "TrainConfig.device must be a non-empty str"),
        ({"device": None}, TypeError, "TrainConfig.device"),
        ({"n_envs": True}, TypeError, "TrainConfig.n_envs must be an int"),
        ({"start_method": 3}, TypeError, "TrainConfig.start_method must be one of None"),
        ({"arena_size": 10.0}, TypeError, "TrainConfig.arena_size"),
        ({"arena_size": (3.0,)}, ValueError, "TrainConfig.arena_size"),
        # The generator's own checks name its fields.
        ({"arena_size": (-1.0, 5.0)}, ValueError, "arena_size"),
        ({"n_dynamic": -2}, ValueError, "n_dynamic"),
    ],
)
def test_bad_fields_are_named(fields: dict, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        TrainConfig(**fields)


def test_from_dict_rejects_unknown_fields() -> None:
    with pytest.raises(ValueError, match="unknown fields \\['n_robots'\\]"):
        TrainConfig.from_dict({"n_robots": 2})
