"""Acceptance: a filter method registered by a plugin outside the package works everywhere.

The plugin (``plugins/filter_method_plugin.py``) registers ``cbf-zone-nobackup``; nothing in
``zcbf_gym`` names it. It runs in the framework-free filter, the Gymnasium wrapper, the
``evaluate`` command (in-process and in worker processes, which import the plugin
themselves), ``list``/``--help`` and the training config.
"""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from plugins import filter_method_plugin
from plugins.filter_method_plugin import NAME
from support.filter_cases import WALL_AHEAD, record_inputs, toward_goal

import zcbf_gym
from zcbf_gym import cli
from zcbf_gym.common.robot_spec import TURTLEBOT3_BURGER
from zcbf_gym.control.filter import SafetyFilter
from zcbf_gym.control.methods import filter_method_names, get_filter_method
from zcbf_gym.training.config import TrainConfig
from zcbf_gym.wrappers import FILTER_INFO_KEYS, SafetyFilterWrapper

gym.register_envs(zcbf_gym)
PLUGIN = "plugins.filter_method_plugin"


def test_the_plugin_method_is_registered_with_its_declared_behaviour() -> None:
    method = get_filter_method(NAME)
    assert method is filter_method_plugin.METHOD and NAME in filter_method_names()
    assert method.zones and method.safe_input == "qp" and not method.uses_backup
    assert SafetyFilter(TURTLEBOT3_BURGER, method=NAME)._backup.solver is None  # no MPC built


def test_safety_filter_matches_cbf_zone_until_its_backup_and_never_backs_up() -> None:
    inputs = record_inputs(seed=0, steps=50)  # cbf-zone gets stuck at the wall
    full = SafetyFilter(TURTLEBOT3_BURGER, method="cbf-zone")
    # An unregistered FilterMethod object works as well as the registered name.
    renamed = dataclasses.replace(get_filter_method(NAME), name="nobackup-unregistered")
    plugins = [SafetyFilter(TURTLEBOT3_BURGER, method=m) for m in (NAME, renamed)]
    backup_seen = False
    for step in inputs:
        u_full, d_full = full.filter(step.u_nom, step.scan, step.pose, step.time, step.goal)
        answers = [f.filter(step.u_nom, step.scan, step.pose, step.time, step.goal)
                   for f in plugins]  # fmt: skip
        backup_seen |= d_full.mode == "backup"
        for u, diagnostics in answers:
            assert diagnostics.mode != "backup"
            if not backup_seen:  # same QP in the same zones: the same input, bit for bit
                np.testing.assert_array_equal(u, u_full)
        np.testing.assert_array_equal(answers[0][0], answers[1][0])
    assert backup_seen  # the scene does tell the two methods apart
    assert plugins[0].method == NAME and plugins[1].method == "nobackup-unregistered"


def test_wrapper_keeps_the_robot_safe_with_the_plugin_method() -> None:
    env = SafetyFilterWrapper(gym.make("zcbf_gym/Navigation-v0", scenario=WALL_AHEAD),
                              method=NAME)  # fmt: skip
    assert env.method == NAME and env.safety_filter.filter_method.name == NAME
    _, info = env.reset(seed=0)
    assert set(FILTER_INFO_KEYS) <= set(info)
    intervened = False
    for _ in range(80):
        _, _, terminated, truncated, info = env.step(toward_goal(env))
        assert set(FILTER_INFO_KEYS) <= set(info)
        assert not info["collision"] and info["min_clearance"] > 0.0
        assert not info["filter_h_min"] < 0.0  # nan (no track) or >= 0
        assert info["filter_mode"] != "backup"
        intervened |= info["filter_intervened"]
        if terminated or truncated:
            break
    assert intervened
    env.close()


@pytest.mark.parametrize("workers", ["1", pytest.param("2", marks=pytest.mark.slow)])
def test_evaluate_runs_the_plugin_method(tmp_path: Path, workers: str) -> None:
    argv = ["evaluate", "--plugin", PLUGIN, "--methods", NAME, "--scenarios", "paper-static-1",
            "--seeds", "0", "--max-steps", "150", "--workers", workers, "--no-figures", "-q",
            "--out", str(tmp_path)]  # fmt: skip
    assert cli.main(argv) == 0
    with open(tmp_path / "tables" / "outcomes.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    assert [(row["method"], row["collisions"]) for row in rows] == [("CBF-Zone (no backup)", "0")]
    (episode,) = tmp_path.glob(f"episodes/{NAME}__*.json")
    summary = json.loads(episode.read_text())["summary"]
    assert summary["method"] == NAME and summary["policy"] == "mpc"
    assert summary["steps"] >= 1 and summary["collisions"] == 0


def test_list_and_help_show_the_plugin_method(capsys: pytest.CaptureFixture[str]) -> None:
    path = Path(filter_method_plugin.__file__)  # the same module by path: loaded once
    assert cli.main(["list", "--plugin", PLUGIN, "--plugin", str(path)]) == 0
    listing = capsys.readouterr().out
    assert NAME in listing.split("filters: ")[1].splitlines()[0]
    assert NAME in listing.split("evaluation methods: ")[1]
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["evaluate", "--plugin", PLUGIN, "--help"])
    assert exit_info.value.code == 0
    assert NAME in "".join(capsys.readouterr().out.split())  # help wraps at hyphens


def test_bad_plugins_are_one_line_errors(tmp_path: Path) -> None:
    raising = tmp_path / "raising_plugin.py"
    raising.write_text("raise RuntimeError('plugin broke')\n")
    duplicate = tmp_path / "duplicate_plugin.py"
    duplicate.write_text(
        "from zcbf_gym.control.methods import FilterMethod, register_filter_method\n"
        "register_filter_method(FilterMethod('cbf-zone', 'Again'))\n"
    )
    cases = [
        ("no_such_plugin_module", "ModuleNotFoundError: No module named 'no_such_plugin_module'"),
        (str(raising), "RuntimeError: plugin broke"),
        (str(duplicate), "filter method 'cbf-zone' is already registered"),
        (str(tmp_path / "missing.py"), "does not exist"),
    ]
    for spec, message in cases:
        with pytest.raises(SystemExit) as exit_info:
            cli.main(["run", "--plugin", spec, "--out", str(tmp_path / "out")])
        assert exit_info.value.code == 2
        line = str(exit_info.value)
        assert line.startswith("zcbf-gym run: error: --plugin ") and message in line
        assert "\n" not in line
    assert get_filter_method("cbf-zone").label == "MPC-CBF-Zone"  # not replaced
    assert not (tmp_path / "out").exists()


def test_training_config_accepts_the_plugin_method() -> None:
    from zcbf_gym.training.envs import make_training_env

    assert TrainConfig(filter_method=NAME).filter_method == NAME
    env = make_training_env(NAME, max_episode_steps=5, plugins=(PLUGIN,))
    assert isinstance(env, SafetyFilterWrapper) and env.method == NAME
    env.close()


def test_workers_get_the_plugins_file_not_a_name_only_this_sys_path_resolves() -> None:
    """Ray's workers do not share pytest's (or a user's cwd) ``sys.path`` entry that made
    ``plugins.filter_method_plugin`` importable: they are handed the module's file."""
    from zcbf_gym.plugins import load_plugin, loaded_plugins

    load_plugin(PLUGIN)
    assert str(Path(filter_method_plugin.__file__).resolve()) in loaded_plugins()
    assert PLUGIN not in loaded_plugins()
