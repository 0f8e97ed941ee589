"""YAML/JSON scenario files: exact round trips and errors that name the offending path."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from zcbf_gym.envs.generator import GeneratorConfig, generate_scenario
from zcbf_gym.envs.layouts import LAYOUT_NAMES, get_layout
from zcbf_gym.envs.scenario import (
    Bounce,
    Box,
    Circle,
    Obstacle,
    Orbit,
    Polygon,
    RandomWalk,
    Waypoints,
)
from zcbf_gym.envs.scenario_io import (
    load_scenario,
    save_scenario,
    scenario_from_dict,
    scenario_to_dict,
)

EXAMPLE = """
name: course
description: a hand-written file
arena: {x_min: -1, y_min: -3, x_max: 9, y_max: 3}
start: [0, 0, 0]
goals: [[6, 0], [6, 2]]
obstacles:
  - name: crate
    shape: {type: box, width: 0.4, height: 0.3}
    position: [3, 0]
  - shape: {type: circle, radius: 2e-1}
    position: [5, 1]
    motion: {type: bounce, velocity: [0, 0.1], region: [4.5, -2, 5.5, 1.5]}
  - shape: {type: polygon, vertices: [[0, 0], [0.4, 0], [0, 0.4]]}
    position: [1.5, -2]
    angle: 0.5
    motion: null
"""


def base() -> dict:
    # PyYAML's own SafeLoader reads "2e-1" as a string; the scenario loader does not.
    return yaml.safe_load(EXAMPLE.replace("2e-1", "0.2"))


def test_hand_written_yaml_loads_with_defaults(tmp_path):
    path = tmp_path / "course.yaml"
    path.write_text(EXAMPLE)
    s = load_scenario(path)
    assert s.name == "course" and s.goals == ((6.0, 0.0), (6.0, 2.0))
    assert s.obstacles[0].shape == Box(0.4, 0.3) and s.obstacles[0].motion is None
    assert s.obstacles[0].angle == 0.0 and s.obstacles[0].name == "crate"
    # "2e-1" is a string in YAML 1.1; the loader reads it as the float the user meant.
    assert s.obstacles[1].shape == Circle(0.2)
    assert s.obstacles[1].motion == Bounce((0.0, 0.1), (4.5, -2.0, 5.5, 1.5))
    assert isinstance(s.obstacles[2].shape, Polygon) and s.obstacles[2].motion is None
    assert s.robot_radius == 0.105 and s.clearance_margin == 0.05
    hash(s)  # lists were turned into tuples


def _all_motions_scenario():
    config = GeneratorConfig(n_static=6, n_dynamic=4, shape_mix=(1, 1, 1), n_goals=3)
    for seed in range(200):
        s = generate_scenario(config, np.random.default_rng(seed))
        kinds = {type(o.motion) for o in s.obstacles if o.motion is not None}
        if kinds == {Bounce, Waypoints, Orbit, RandomWalk}:
            return s
    raise AssertionError("no seed gave all four motion types")


@pytest.mark.parametrize("suffix", [".yaml", ".yml", ".json"])
def test_round_trip_is_exact(tmp_path, suffix):
    scenarios = [get_layout(name) for name in LAYOUT_NAMES] + [_all_motions_scenario()]
    for i, s in enumerate(scenarios):
        path = save_scenario(s, tmp_path / f"s{i}{suffix}")
        loaded = load_scenario(path)
        assert loaded == s
        assert loaded.description == s.description


def test_dict_round_trip_and_plain_types():
    s = get_layout("paper-dynamic")
    data = scenario_to_dict(s)
    json.dumps(data)  # plain data only
    assert data["obstacles"][6]["motion"]["type"] == "bounce"
    assert scenario_from_dict(data) == s


def _set(data: dict, path: list, value) -> dict:
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return data


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (
            ["obstacles", 2, "shape", "type"],
            "star",
            "obstacles[2].shape.type: unknown shape 'star' (allowed: circle, box, polygon)",
        ),
        (
            ["obstacles", 1, "motion", "type"],
            "teleport",
            "obstacles[1].motion.type: unknown motion 'teleport' (allowed: bounce, waypoints, "
            "orbit, random_walk)",
        ),
        (["obstacles", 0, "shape", "depth"], 1.0, "obstacles[0].shape: unknown key 'depth'"),
        (["obstacles", 0, "colour"], "red", "obstacles[0]: unknown key 'colour'"),
        (["goal"], [1, 1], "scenario: unknown key 'goal'"),
        (["arena", "z_max"], 1.0, "arena: unknown key 'z_max'"),
        (
            ["obstacles", 1, "shape", "radius"],
            -0.2,
            "obstacles[1].shape: Circle.radius must be a real number > 0",
        ),
        (
            ["obstacles", 0, "position"],
            [3, 0, 1],
            "obstacles[0]: Obstacle 'crate'.position must hold 2",
        ),
        (
            ["obstacles", 0, "position"],
            ["a", 0],
            "obstacles[0]: Obstacle 'crate'.position[0] must be a real",
        ),
        (
            ["obstacles", 1, "motion", "velocity"],
            [0, 0],
            "obstacles[1].motion: Bounce.velocity must be non-zero",
        ),
        (
            ["obstacles", 2, "shape", "vertices"],
            [[0, 0], [0, 0.4], [0.4, 0]],
            "obstacles[2].shape: Polygon",
        ),
        (["obstacles", 1], "circle", "obstacles[1]: expected a mapping"),
        (["obstacles"], {"a": 1}, "obstacles: expected a list"),
        (["goals"], [], "Scenario.goals needs at least 1"),
        (
            ["obstacles", 0, "position"],
            [5.1, 1.0],
            "obstacles[0] (name 'crate') overlaps obstacles[1]",
        ),
        (["goals", 1], [3.0, 0.1], "goals[1] (3.0, 0.1) is inside the obstacles[0] (name 'crate')"),
    ],
)
def test_errors_name_the_path(path, value, message):
    with pytest.raises(ValueError) as error:
        scenario_from_dict(_set(base(), path, value))
    assert message in str(error.value)


@pytest.mark.parametrize(
    ("path", "message"),
    [
        (["obstacles", 0, "shape"], "obstacles[0]: missing key 'shape'"),
        (["obstacles", 1, "shape", "radius"], "obstacles[1].shape: missing key 'radius'"),
        (["obstacles", 0, "shape", "type"], "obstacles[0].shape: missing key 'type'"),
        (["arena"], "scenario: missing key 'arena'"),
    ],
)
def test_missing_keys_are_named(path, message):
    data = base()
    node = data
    for key in path[:-1]:
        node = node[key]
    del node[path[-1]]
    with pytest.raises(ValueError) as error:
        scenario_from_dict(data)
    assert message in str(error.value)


def test_file_errors_start_with_the_file_path(tmp_path):
    path = tmp_path / "bad.json"
    data = _set(base(), ["obstacles", 2, "shape", "type"], "star")
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=r"bad\.json: obstacles\[2\]\.shape\.type: unknown shape"):
        load_scenario(path)
    broken = tmp_path / "broken.yaml"
    broken.write_text("arena: [1, 2\n")
    with pytest.raises(ValueError, match="cannot parse"):
        load_scenario(broken)
    with pytest.raises(ValueError, match=r"unknown scenario file type '\.txt'"):
        load_scenario(tmp_path / "x.txt")
    with pytest.raises(FileNotFoundError):
        load_scenario(tmp_path / "missing.yaml")


def test_saved_yaml_is_readable(tmp_path):
    s = get_layout("paper-static-1")
    text = save_scenario(s, tmp_path / "s.yaml").read_text()
    assert "type: circle" in text and "name: paper-static-1" in text
    assert yaml.safe_load(text)["goals"] == [[6.0, 0.0]]


def test_obstacle_fields_survive_round_trip():
    obstacle = Obstacle(
        Circle(0.2), (1.0, 1.0), 0.25, Waypoints(((2.0, 1.0), (2.0, 2.0)), 0.05), "w"
    )
    s = get_layout("paper-static-1")
    data = scenario_to_dict(s)
    data["obstacles"].append(
        scenario_to_dict(type(s)(s.arena, (obstacle,), s.start, s.goals))["obstacles"][0]
    )
    assert scenario_from_dict(data).obstacles[-1] == obstacle


# ---------------------------------------------------------------- hardening
@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        ("dup.yaml", EXAMPLE + "start: [1, 1, 0]\n", r"dup\.yaml: duplicate key 'start' at line"),
        (
            "dup_nested.yaml",
            EXAMPLE.replace("width: 0.4,", "width: 0.4, width: 0.5,"),
            r"dup_nested\.yaml: duplicate key 'width'",
        ),
        (
            "dup.json",
            '{"arena": {"x_min": -1, "y_min": -1, "x_max": 5, "y_max": 1}, "start": [0, 0, 0],'
            ' "goals": [[3, 0]], "goals": [[4, 0]]}',
            r"dup\.json: duplicate key 'goals'",
        ),
    ],
)
def test_duplicate_keys_are_refused_naming_key_and_file(tmp_path, name, text, message):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        load_scenario(path)


def test_binary_file_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "picture.yaml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe")
    with pytest.raises(ValueError, match=r"picture\.yaml: not a UTF-8 text scenario file"):
        load_scenario(path)


def test_unreachable_goal_warns_at_load_time(tmp_path):
    import warnings

    from zcbf_gym.envs.scenario_checks import UnreachableGoalWarning

    data = {
        "arena": {"x_min": -1.0, "y_min": -1.0, "x_max": 7.0, "y_max": 1.0},
        "start": [0.0, 0.0, 0.0],
        "goals": [[5.0, 0.0]],
        # A wall across the corridor, touching neither side wall closely enough to pass.
        "obstacles": [{"shape": {"type": "box", "width": 0.2, "height": 1.9}, "position": [2, 0]}],
    }
    path = tmp_path / "walled.json"
    path.write_text(json.dumps(data))
    with pytest.warns(UnreachableGoalWarning, match=r"walled\.json: goals\[0\] \(5.0, 0.0\) not"):
        load_scenario(path)
    data["obstacles"] = []
    path.write_text(json.dumps(data))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_scenario(path)


def test_reachability_of_a_huge_arena_uses_a_coarser_grid():
    from zcbf_gym.envs.scenario import Arena, Scenario
    from zcbf_gym.envs.scenario_checks import unreachable_goals

    scenario = Scenario(Arena(0.0, 0.0, 1000.0, 500.0), (), (1.0, 1.0, 0.0), ((990.0, 490.0),))
    assert unreachable_goals(scenario) == []


def test_unhashable_yaml_key_is_a_parse_error_not_a_crash(tmp_path):
    path = tmp_path / "odd.yaml"
    path.write_text("? [1, 2]\n: 3\n")
    with pytest.raises(ValueError, match=r"(?s)odd\.yaml: cannot parse: .*unhashable key"):
        load_scenario(path)
