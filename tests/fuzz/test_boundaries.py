"""Property 1: at the API boundaries bad input raises only the documented ValueError/TypeError.

Config constructors, LaserScan, NavigationEnv (and gym.make) keyword arguments, env.step
actions, scenario dicts and files, and SafetyFilter.filter arguments. A crash of any other
type (OverflowError, KeyError, AttributeError, numpy's own errors) is a bug: the caller
cannot tell a refused argument from a broken package.
"""

from __future__ import annotations

import dataclasses
import json
import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
import yaml
from fuzz.profiles import fuzz_settings
from fuzz.strategies import ANY_VALUE, actions, field_values, scans
from hypothesis import given
from hypothesis import strategies as st

import zcbf_gym
from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.common.robot_spec import TURTLEBOT3_BURGER, RobotSpec
from zcbf_gym.control.config import FilterConfig
from zcbf_gym.control.filter import SafetyFilter
from zcbf_gym.envs.layouts import get_layout
from zcbf_gym.envs.lidar_model import LidarConfig
from zcbf_gym.envs.navigation import NavigationEnv
from zcbf_gym.envs.scenario_io import load_scenario, scenario_from_dict, scenario_to_dict
from zcbf_gym.perception.config import PerceptionConfig

gym.register_envs(zcbf_gym)
DOCUMENTED = (ValueError, TypeError)
WITH_FILES = (*DOCUMENTED, FileNotFoundError)  # a scenario path that does not exist


@st.composite
def config_kwargs(draw, cls: type) -> dict:
    """Up to three fields of ``cls`` set to values in and out of range (the rest default)."""
    defaults = {f.name: f.default for f in dataclasses.fields(cls)}
    defaults = {k: v for k, v in defaults.items() if v is not dataclasses.MISSING}
    names = draw(st.lists(st.sampled_from(sorted(defaults)), max_size=3, unique=True))
    return {name: draw(field_values(defaults[name])) for name in names}


def constructs_or_refuses(build, documented: tuple = DOCUMENTED) -> object | None:
    """``build()``, or None if it raised a documented error; anything else propagates."""
    try:
        return build()
    except documented:
        return None


@pytest.mark.parametrize("cls", [PerceptionConfig, FilterConfig, LidarConfig])
@fuzz_settings(2.0)
@given(data=st.data())
def test_configs_refuse_bad_fields_by_name(cls, data) -> None:
    kwargs = data.draw(config_kwargs(cls))
    constructs_or_refuses(lambda: cls(**kwargs))


robot_fields = st.fixed_dictionaries(
    {"name": st.text(max_size=3) | ANY_VALUE},
    optional={
        "radius": st.floats(-1, 3) | ANY_VALUE,
        "v_max": st.floats(-1, 11) | ANY_VALUE,
        "w_max": st.floats(-1, 21) | ANY_VALUE,
        "v_min": st.floats(-11, 1) | ANY_VALUE,
        "extra_matrix": st.lists(st.lists(st.floats() | ANY_VALUE, max_size=3), max_size=2)
        | ANY_VALUE,
        "extra_bound": st.lists(st.floats() | ANY_VALUE, max_size=2) | ANY_VALUE,
    },
)


@fuzz_settings(2.0)
@given(kwargs=robot_fields)
def test_robot_spec_refuses_bad_fields(kwargs) -> None:
    kwargs = {"radius": 0.1, "v_max": 0.2, "w_max": 2.0, **kwargs}
    spec = constructs_or_refuses(lambda: RobotSpec(**kwargs))
    if spec is not None:
        A, b = spec.input_set
        assert np.all(np.isfinite(A)) and np.all(b >= 0.0)


@fuzz_settings(2.0)
@given(
    angle_min=ANY_VALUE | st.floats(),
    angle_increment=ANY_VALUE | st.floats(),
    range_min=ANY_VALUE | st.floats(),
    range_max=ANY_VALUE | st.floats(),
    ranges=ANY_VALUE | st.lists(ANY_VALUE, max_size=3),
)
def test_laser_scan_refuses_bad_fields(
    angle_min, angle_increment, range_min, range_max, ranges
) -> None:
    scan = constructs_or_refuses(
        lambda: LaserScan(angle_min, angle_increment, range_min, range_max, ranges)
    )
    if scan is not None:
        assert scan.ranges.dtype == np.float64 and scan.ranges.ndim == 1
        assert math.isfinite(scan.angle_increment) and scan.angle_increment != 0.0


ENV_KWARGS = st.fixed_dictionaries(
    {},
    optional={
        "scenario": st.sampled_from(("paper-static-1", "random", "nope", "x.yaml")) | ANY_VALUE,
        "robot": st.sampled_from(("turtlebot3_waffle", "r2d2")) | ANY_VALUE,
        "lidar": st.fixed_dictionaries({}, optional={"num_beams": ANY_VALUE, "fov": ANY_VALUE})
        | ANY_VALUE,
        "control_period": st.floats(-1, 2) | ANY_VALUE,
        "substeps": st.integers(-2, 200) | ANY_VALUE,
        "goal_tolerance": st.floats(-1, 20) | ANY_VALUE,
        "goal_range": ANY_VALUE,
        "reward": st.fixed_dictionaries({}, optional={"collision": ANY_VALUE}) | ANY_VALUE,
        "render_mode": st.sampled_from((None, "rgb_array", "ansi")) | ANY_VALUE,
        "n_static": st.integers(-2, 50) | ANY_VALUE,
        "bogus_setting": ANY_VALUE,
    },
)


@fuzz_settings(1.0)
@given(kwargs=ENV_KWARGS, via_make=st.booleans())
def test_env_kwargs_refuse_bad_values(kwargs, via_make) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the documented UserWarning for ignored settings
        # gym.make reads render_mode itself first (and crashes with AttributeError on a
        # non-str one: gymnasium's registration, not this package), so only strings there.
        if via_make and isinstance(kwargs.get("render_mode"), (str, type(None))):
            env = constructs_or_refuses(
                lambda: gym.make("zcbf_gym/Navigation-v0", **kwargs), WITH_FILES
            )
        else:
            env = constructs_or_refuses(lambda: NavigationEnv(**kwargs), WITH_FILES)
    if env is not None:
        env.close()


@pytest.fixture(scope="module")
def env() -> NavigationEnv:
    env = NavigationEnv("paper-static-1")
    env.reset(seed=0)
    yield env
    env.close()


@fuzz_settings(4.0)
@given(action=actions())
def test_env_step_refuses_bad_actions(env, action) -> None:
    try:
        obs, reward, terminated, truncated, _ = env.step(action)
    except DOCUMENTED:
        return
    assert np.all(np.isfinite(obs)) and math.isfinite(reward)
    if terminated or truncated:
        env.reset(seed=0)


def mutated(data: object, draw) -> object:
    """``data`` with one entry replaced, removed, or a key added, anywhere in the tree."""
    if isinstance(data, dict) and data and draw(st.booleans()):
        key = draw(st.sampled_from(sorted(data)))
        copy = dict(data)
        action = draw(st.sampled_from(("recurse", "drop", "add")))
        if action == "recurse":
            copy[key] = mutated(copy[key], draw)
        elif action == "drop":
            del copy[key]
        else:
            copy[draw(st.text(max_size=4))] = draw(ANY_VALUE)
        return copy
    if isinstance(data, list) and data and draw(st.booleans()):
        i = draw(st.integers(0, len(data) - 1))
        return [*data[:i], mutated(data[i], draw), *data[i + 1 :]]
    return draw(
        ANY_VALUE
        | st.floats(-1e9, 1e9)
        | st.sampled_from(({}, [], [1.0, 2.0], {"type": "circle"}, 1e308, -0.0))
    )


BASE_SCENARIO = scenario_to_dict(get_layout("paper-static-5"))


@fuzz_settings(4.0)
@given(data=st.data())
def test_scenario_dicts_refuse_bad_entries(data) -> None:
    scenario = mutated(json.loads(json.dumps(BASE_SCENARIO)), data.draw)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        constructs_or_refuses(lambda: scenario_from_dict(scenario))


def scenario_texts() -> st.SearchStrategy[tuple[str, str]]:
    """Scenario files: valid, mutated, malformed, with a key repeated, or arbitrary text."""
    base_yaml = yaml.safe_dump(BASE_SCENARIO)
    base_json = json.dumps(BASE_SCENARIO, indent=1)

    @st.composite
    def build(draw):
        suffix = draw(st.sampled_from((".yaml", ".json", ".yml")))
        text = base_json if suffix == ".json" else base_yaml
        lines = text.splitlines()
        how = draw(st.sampled_from(("valid", "duplicate", "cut", "garbage", "mutated")))
        if how == "duplicate":
            i = draw(st.integers(0, len(lines) - 1))
            lines.insert(i, lines[i])
        elif how == "cut":
            lines = lines[: draw(st.integers(0, len(lines)))]
        elif how == "garbage":
            lines = [draw(st.text(max_size=40))]
        elif how == "mutated":
            data = mutated(json.loads(base_json), draw)
            try:
                text = json.dumps(data) if suffix == ".json" else yaml.safe_dump(data)
            except (TypeError, ValueError, yaml.YAMLError):
                text = repr(data)
            lines = text.splitlines()
        return suffix, "\n".join(lines)

    return build()


@fuzz_settings(3.0)
@given(file=scenario_texts())
def test_scenario_files_refuse_bad_content(tmp_path_factory, file) -> None:
    suffix, text = file
    path = tmp_path_factory.mktemp("scenario") / f"s{suffix}"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        constructs_or_refuses(lambda: load_scenario(path))


@pytest.fixture(scope="module")
def cbf_filter() -> SafetyFilter:
    return SafetyFilter(TURTLEBOT3_BURGER, method="cbf-zone")


@fuzz_settings(3.0)
@given(
    u_nom=actions(),
    scan=scans(max_beams=64) | ANY_VALUE,
    pose=ANY_VALUE | st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
    time=ANY_VALUE,
    goal=st.none() | actions(),
)
def test_filter_refuses_bad_arguments(cbf_filter, u_nom, scan, pose, time, goal) -> None:
    cbf_filter.reset()
    try:
        u, _ = cbf_filter.filter(u_nom, scan, pose, time, goal)
    except DOCUMENTED:
        return
    A, b = TURTLEBOT3_BURGER.input_set
    assert np.all(np.isfinite(u)) and np.all(A @ u <= b + 1e-9)


def test_filter_refuses_time_going_backwards(cbf_filter) -> None:
    cbf_filter.reset()
    scan = LaserScan(0.0, 0.1, 0.1, 3.5, np.full(10, np.inf))
    cbf_filter.filter(np.zeros(2), scan, np.zeros(3), 1.7e9)
    with pytest.raises(ValueError, match="backwards"):
        cbf_filter.filter(np.zeros(2), scan, np.zeros(3), 1.7e9 - 1e-6)
