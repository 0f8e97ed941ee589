"""SafetyMetricsCallback and TrainingCounters on scripted steps with known outcomes."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from stable_baselines3.common.logger import Logger

from zcbf_gym.training.callbacks import SafetyMetricsCallback, TrainingCounters


def info(kind: str = "", intervened: bool | None = None, **extra) -> dict:
    data = {"collision": kind != "", "collision_kind": kind, "is_success": False, **extra}
    if intervened is not None:
        data["filter_intervened"] = intervened
    return data


def make_callback() -> tuple[SafetyMetricsCallback, Logger]:
    logger = Logger(folder=None, output_formats=[])
    callback = SafetyMetricsCallback()
    callback.model = SimpleNamespace(logger=logger, num_timesteps=0)  # what BaseCallback reads
    return callback, logger


def step(callback: SafetyMetricsCallback, infos: list[dict], dones: list[bool]) -> None:
    callback.update_locals({"infos": infos, "dones": np.array(dones)})
    assert callback.on_step()


def test_counts_collisions_by_kind_episodes_and_interventions() -> None:
    callback, logger = make_callback()
    callback.on_rollout_start()
    step(callback, [info(intervened=True), info(intervened=False)], [False, False])
    step(
        callback,
        [info("static", intervened=False, episode={"r": -5.0}), info(intervened=True)],
        [True, False],
    )
    step(
        callback,
        [
            info(intervened=False, is_success=True, episode={"r": 12.5}),
            info("moving", intervened=True, episode={"r": -3.0}),
        ],
        [True, True],
    )
    step(callback, [info("wall", intervened=False), info(intervened=False)], [True, False])
    callback.on_rollout_end()
    counters = callback.counters
    assert (counters.steps, counters.filtered_steps, counters.interventions) == (8, 8, 3)
    assert counters.collisions == 3
    assert (counters.collisions_static, counters.collisions_moving, counters.collisions_wall) == (
        1,
        1,
        1,
    )
    assert counters.collisions_static_or_wall == 2
    assert (counters.episodes, counters.successes) == (4, 1)
    assert counters.episode_returns == [-5.0, 12.5, -3.0]  # the wall episode had no Monitor info
    assert counters.success_rate == 0.25 and counters.intervention_rate == 3 / 8
    values = logger.name_to_value
    assert values["safety/cumulative_cost"] == 3
    assert values["safety/collisions_static_or_wall"] == 2
    assert values["safety/collisions_moving"] == 1
    assert values["safety/intervention_rate"] == pytest.approx(3 / 8)
    assert values["safety/episodes"] == 4
    assert values["time/collection_fps"] > 0.0 and len(counters.rollout_fps) == 1


def test_rollout_rate_is_per_rollout_and_cumulative_rate_is_overall() -> None:
    callback, logger = make_callback()
    callback.on_rollout_start()
    step(callback, [info(intervened=True), info(intervened=True)], [False, False])
    callback.on_rollout_end()
    callback.on_rollout_start()
    step(callback, [info(intervened=False), info(intervened=False)], [False, False])
    step(callback, [info(intervened=False), info(intervened=True)], [False, False])
    callback.on_rollout_end()
    values = logger.name_to_value
    assert values["safety/intervention_rate"] == pytest.approx(1 / 4)
    assert values["safety/intervention_rate_cumulative"] == pytest.approx(3 / 6)


def test_unfiltered_runs_have_no_intervention_rate() -> None:
    callback, logger = make_callback()
    callback.on_rollout_start()
    step(callback, [info(), info("static")], [False, True])
    callback.on_rollout_end()
    assert "safety/intervention_rate" not in logger.name_to_value
    assert math.isnan(callback.counters.intervention_rate)
    data = callback.counters.to_dict()
    assert data["intervention_rate"] is None and data["collisions_static"] == 1
    json.dumps(data)  # JSON-ready


def test_counters_to_dict_summaries() -> None:
    counters = TrainingCounters(episodes=2, successes=1)
    counters.episode_returns.extend([1.0, 3.0])
    counters.rollout_fps.extend([10.0, 30.0, 20.0])
    data = counters.to_dict()
    assert data["success_rate"] == 0.5 and data["mean_return"] == 2.0
    assert data["mean_return_last_100"] == 2.0 and data["median_rollout_fps"] == 20.0
    assert TrainingCounters().to_dict()["mean_return"] is None
