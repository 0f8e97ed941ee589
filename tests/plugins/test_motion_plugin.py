"""Acceptance test of the motion registry from outside the package: the figure-eight plugin
(tests/plugins/motion_plugin.py) in Python, in files, in the env, the filter and the CLI.

The plugin is imported (so registered) by a fixture for this module's tests only and
unregistered after them: the other tests see the built-in kinds alone (some list them).
"""

from __future__ import annotations

import importlib
import json
import math

import gymnasium as gym
import numpy as np
import pymunk
import pytest
from gymnasium.utils.env_checker import check_env

import zcbf_gym  # noqa: F401  (registers the env)
from zcbf_gym import cli
from zcbf_gym.envs.geometry import point_clearance, swept_shapes, world_vertices
from zcbf_gym.envs.motion_registry import (
    get_motion,
    motion_names,
    register_motion,
    unregister_motion,
)
from zcbf_gym.envs.scenario import Arena, Box, Circle, Obstacle, Orbit, Scenario
from zcbf_gym.envs.scenario_io import (
    load_scenario,
    save_scenario,
    scenario_from_dict,
    scenario_to_dict,
)
from zcbf_gym.wrappers import SafetyFilterWrapper

ENV_ID = "zcbf_gym/Navigation-v0"


@pytest.fixture(scope="module", autouse=True)
def eight():
    """The plugin's motion class, registered for the tests of this module."""
    plugin = importlib.import_module("plugins.motion_plugin")  # registers on first import
    register_motion(plugin.FigureEight)  # a no-op then; registers again after a teardown
    yield plugin.FigureEight
    unregister_motion("figure_eight")


@pytest.fixture(scope="module")
def scenario(eight):
    disc = Obstacle(Circle(0.2), (3.5, 0.0), motion=eight((0.8, 0.5), 12.0), name="eight")
    crate = Obstacle(Box(0.3, 0.2), (6.0, -1.8), 0.5, eight((0.5, 0.3), 9.0), name="crate")
    orbiter = Obstacle(Circle(0.15), (6.0, 2.0), motion=Orbit((6.0, 1.4), 0.3))
    return Scenario(
        Arena(-1.0, -3.0, 9.0, 3.0),
        (disc, crate, orbiter),
        (0.0, 0.0, 0.0),
        ((7.5, 0.0),),
        name="figure-eight",
    )


def test_the_plugin_is_registered_under_its_file_name(eight):
    assert "figure_eight" in motion_names()
    assert get_motion("figure_eight") is eight
    assert motion_names()[:4] == ("bounce", "waypoints", "orbit", "random_walk")


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_files_round_trip_the_plugin_motion(eight, scenario, tmp_path, suffix):
    path = save_scenario(scenario, tmp_path / f"eight{suffix}")
    assert "figure_eight" in path.read_text()
    loaded = load_scenario(path)
    assert loaded == scenario
    assert loaded.obstacles[0].motion == eight((0.8, 0.5), 12.0)


def run(env: gym.Env, seed: int, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Observations and obstacle positions of ``steps`` seeded random actions."""
    observation, _ = env.reset(seed=seed)
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (steps, 2)).astype(np.float32)
    observations, positions = [observation], [env.unwrapped.ground_truth()["obstacle_positions"]]
    for action in actions:
        observation, _, terminated, truncated, _ = env.step(action)
        observations.append(observation)
        positions.append(env.unwrapped.ground_truth()["obstacle_positions"])
        if terminated or truncated:
            break
    return np.array(observations), np.array(positions)


def test_the_env_moves_the_obstacle_on_its_eight_inside_its_swept_area(scenario):
    env = gym.make(ENV_ID, scenario=scenario)
    _, positions = run(env, seed=3, steps=150)
    period = env.unwrapped.control_period
    times = period * np.arange(len(positions))
    expected = np.column_stack(
        (3.5 + 0.8 * np.sin(2 * math.pi * times / 12.0), 0.5 * np.sin(4 * math.pi * times / 12.0))
    )
    np.testing.assert_allclose(positions[:, 0], expected, atol=1e-12)
    for index, obstacle in enumerate(scenario.obstacles[:2]):
        swept = swept_shapes(obstacle, pymunk.Body(body_type=pymunk.Body.STATIC))
        travelled = np.ptp(positions[:, index], axis=0)
        assert travelled.min() > 0.2  # it does move, in x and y
        for centre in positions[:, index]:
            if isinstance(obstacle.shape, Circle):
                assert point_clearance(swept, centre) <= -obstacle.shape.radius + 1e-9
            else:
                for corner in world_vertices(obstacle, centre):
                    assert point_clearance(swept, corner) <= 1e-9


def test_same_seed_same_trajectory_from_the_object_and_from_a_file(scenario, tmp_path):
    path = save_scenario(scenario, tmp_path / "eight.yaml")
    first = run(gym.make(ENV_ID, scenario=scenario), seed=5, steps=60)
    again = run(gym.make(ENV_ID, scenario=str(path)), seed=5, steps=60)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)


def test_the_env_with_the_plugin_passes_gymnasiums_checker(scenario):
    check_env(gym.make(ENV_ID, scenario=scenario).unwrapped, skip_render_check=True)


def test_the_safety_filter_tracks_and_avoids_the_plugin_obstacle(scenario):
    env = SafetyFilterWrapper(gym.make(ENV_ID, scenario=scenario, max_episode_steps=120))
    env.reset(seed=0)
    tracks, clearances = [], []
    for _ in range(120):
        _, _, terminated, truncated, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        tracks.append(info["filter_n_tracks"])
        clearances.append(info["min_clearance"])
        assert not info["collision"]
        if terminated or truncated:
            break
    assert max(tracks) >= 1
    assert min(clearances) > 0.0


@pytest.mark.parametrize("workers", ["1", pytest.param("2", marks=pytest.mark.slow)])
def test_cli_evaluate_runs_a_scenario_file_with_the_plugin_motion(
    scenario, tmp_path, capsys, workers: str
):
    """``--plugin`` names the motion's module: worker processes (``--workers 2``) import it
    before they load the scenario file, as this process did."""
    path = save_scenario(scenario, tmp_path / "eight.yaml")
    out = tmp_path / "results"
    argv = ["evaluate", "--plugin", "plugins.motion_plugin", "--scenarios", str(path),
            "--methods", "cbf-zone", "--seeds", "0", "--max-steps", "100", "--workers", workers,
            "--no-figures", "--out", str(out), "--quiet"]  # fmt: skip
    assert cli.main(argv) == 0
    assert "1 episodes (1 run, 0 resumed)" in capsys.readouterr().out
    (row,) = json.loads((out / "index.json").read_text())
    assert row["method"] == "cbf-zone" and row["seed"] == 0
    payload = json.loads((out / "episodes" / f"{row['key']}.json").read_text())
    assert payload["summary"]["steps"] == 100 and payload["summary"]["collisions"] == 0


# ---------------------------------------------------------------- bad parameters
def write_bad(tmp_path, motion: dict):
    data = {
        "arena": {"x_min": -1.0, "y_min": -3.0, "x_max": 9.0, "y_max": 3.0},
        "start": [0.0, 0.0, 0.0],
        "goals": [[7.5, 0.0]],
        "obstacles": [
            {"shape": {"type": "circle", "radius": 0.2}, "position": [3.5, 0.0], "motion": motion}
        ],
    }
    path = tmp_path / "bad.yaml"
    path.write_text(json.dumps(data))  # JSON is YAML
    return path


@pytest.mark.parametrize(
    ("motion", "message"),
    [
        (
            {"type": "figure_eight", "amplitude": [0.8, 0.5], "period": -1.0},
            "bad.yaml: obstacles[0].motion: FigureEight.period must be a real number > 0.0, "
            "got -1.0",
        ),
        (
            {"type": "figure_eight", "amplitude": [0.8, "wide"], "period": 12.0},
            "bad.yaml: obstacles[0].motion: FigureEight.amplitude[1] must be a real number",
        ),
        (
            {"type": "figure_eight", "amplitude": [0.8, 0.5], "period": 0.1},
            "bad.yaml: obstacles[0].motion: FigureEight.amplitude / period (top speed) must be "
            "at most 5.0 m/s",
        ),
        (
            {"type": "figure_eight", "amplitude": [0.8, 0.5], "speed": 1.0},
            "bad.yaml: obstacles[0].motion: unknown key 'speed' (allowed: type, amplitude, period)",
        ),
        (
            {"type": "figure_eight", "amplitude": [0.8, 0.5]},
            "bad.yaml: obstacles[0].motion: missing key 'period'",
        ),
        (
            {"type": "figure-8", "amplitude": [0.8, 0.5], "period": 12.0},
            "bad.yaml: obstacles[0].motion.type: unknown motion 'figure-8' (allowed: bounce, "
            "waypoints, orbit, random_walk, figure_eight",
        ),
    ],
)
def test_bad_plugin_parameters_in_a_file_name_the_file_and_field(tmp_path, motion, message):
    with pytest.raises(ValueError) as error:
        load_scenario(write_bad(tmp_path, motion))
    assert message in str(error.value)


def test_bad_plugin_parameters_in_python_raise_by_kind(eight):
    with pytest.raises(TypeError, match=r"FigureEight\.period must be a real number"):
        eight((0.8, 0.5), "slow")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"FigureEight\.amplitude\[0\] must be a real number > 0"):
        eight((0.0, 0.5), 12.0)


def test_the_swept_area_counts_in_the_scenario_checks(scenario):
    # The start sits where the eight passes (3.5 + 0.8, 0): inside its swept area.
    data = scenario_to_dict(scenario)
    data["start"] = [4.3, 0.0, 0.0]
    with pytest.raises(ValueError, match=r"start \(4.3, 0.0\) is inside the swept area of "
                                         r"obstacles\[0\] \(name 'eight'\)"):  # fmt: skip
        scenario_from_dict(data)
