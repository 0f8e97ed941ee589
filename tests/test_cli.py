"""The zcbf-gym command: short filtered episodes into tmp_path, their files and summary."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from zcbf_gym import cli
from zcbf_gym.envs.scenario import Arena, Scenario
from zcbf_gym.envs.scenario_io import save_scenario
from zcbf_gym.policies import POLICIES, register_policy


def run(tmp_path: Path, *extra: str) -> dict:
    assert cli.main(["run", "--out", str(tmp_path), "--quiet", *extra]) == 0
    return json.loads((tmp_path / "summary.json").read_text())


def test_run_writes_pictures_plots_gif_and_summary(tmp_path, capsys) -> None:
    summary = run(
        tmp_path, "--scenario", "paper-static-1", "--gif", "--seed", "3", "--max-steps", "15"
    )
    assert summary["steps"] == 15 and summary["truncated"] and not summary["terminated"]
    assert summary["time"] == pytest.approx(1.5)
    assert summary["scenario"] == "paper-static-1" and summary["seed"] == 3
    assert (summary["policy"], summary["filter"]) == ("mpc", "cbf-zone")
    assert summary["collisions"] == 0 and summary["min_clearance"] > 0.0
    assert summary["filter_solve_time"]["median"] >= 0.0
    assert summary["policy_time"]["median"] > 0.0
    assert sum(summary["mode_steps"].values()) == 15
    for name in ("", "_trajectory", "_inputs", "_solve_time"):
        with Image.open(tmp_path / f"paper-static-1{name}.png") as picture:
            assert picture.size[0] > 100
    with Image.open(tmp_path / "paper-static-1.gif") as gif:
        assert gif.n_frames == 16  # the reset frame and one per step
    assert "paper-static-1 (mpc + cbf-zone): 15 steps" in capsys.readouterr().out


def test_go_to_goal_reaches_an_open_goal_from_a_scenario_file(tmp_path: Path) -> None:
    scenario = Scenario(Arena(-4.0, -4.0, 5.0, 5.0), (), (0.0, 0.0, 3.0), ((1.5, 1.0),))
    path = tmp_path / "open.json"
    save_scenario(scenario, path)
    summary = run(tmp_path / "o", "--scenario", str(path), "--policy", "go-to-goal")
    assert summary["success"] and summary["goals_reached"] == 1
    assert len(summary["goal_times"]) == 1 and summary["goal_times"][0] == summary["time"]
    assert (tmp_path / "o" / "open.png").exists() and not (tmp_path / "o" / "open.gif").exists()


def test_policies_are_pluggable(tmp_path: Path) -> None:
    seen = []

    class StandStill:
        def predict(self, observation, state=None, episode_start=None):
            seen.append(observation.shape)
            return np.zeros(2, dtype=np.float32), state

    register_policy("still", lambda env: StandStill())
    try:
        summary = run(
            tmp_path, "--scenario", "paper-static-1", "--policy", "still", "--max-steps", "4"
        )
    finally:
        del POLICIES["still"]
    assert len(seen) == 4
    assert summary["policy"] == "still" and summary["return"] < 0.0  # time cost only


def test_bad_command_lines_exit(tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        cli.main(["run", "--policy", "nope", "--out", str(tmp_path)])
    with pytest.raises(SystemExit):
        cli.main(["run", "--filter", "nope", "--out", str(tmp_path)])
    with pytest.raises(SystemExit):
        cli.main(["fly"])


# ---------------------------------------------------------------- bad values: one line, status 2
def _bad_yaml(tmp_path: Path) -> str:
    path = tmp_path / "bad.yaml"
    path.write_text("arena: {x_min: 0, y_min: 0, x_max: 5, y_max: 5}\nstart: [1, 1]\ngoals: []\n")
    return str(path)


def _binary(tmp_path: Path) -> str:
    path = tmp_path / "binary.json"
    path.write_bytes(b"\xff\xfe\x00\x01garbage")
    return str(path)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "--scenario", "nosuch"], "--scenario 'nosuch': unknown scenario 'nosuch'"),
        (["run", "--robot", "bogus"], "--robot: unknown preset 'bogus'; known: "),
        (["run", "--scenario", "{tmp}/missing.yaml"], "No such file or directory"),
        (
            ["run", "--scenario", "{bad_yaml}"],
            r"bad\.yaml: Scenario\.start must hold 3 real numbers",
        ),
        (["run", "--scenario", "{binary}"], r"binary\.json: not a UTF-8 text scenario file"),
        (["run", "--seed", "-1"], "--seed must be >= 0, got -1"),
        (["run", "--max-steps", "0"], "--max-steps must be >= 1, got 0"),
        (["run", "--policy", "nope"], "--policy: unknown policy 'nope'"),
        (["run", "--filter", "nope"], "--filter: unknown filter 'nope'"),
        (["evaluate", "--scenarios", "nosuch"], "--scenarios 'nosuch': unknown scenario"),
        (["evaluate", "--methods", "magic"], r"--methods: unknown methods \['magic'\]"),
        (["evaluate", "--workers", "0"], "--workers must be >= 1, got 0"),
        (["evaluate", "--suite", "random", "--count", "0"], "count must be an int >= 1, got 0"),
        (["evaluate", "--policy", "{tmp}/none.zip"], "--policy: model file .* does not exist"),
        (["train", "--n-envs", "0"], r"TrainConfig\.n_envs"),
        (["enjoy", "--model", "{tmp}/none.zip"], "--model .* is not a file"),
    ],
)
def test_bad_values_print_one_argparse_line_and_exit_2(tmp_path, capsys, argv, message) -> None:
    out = tmp_path / "out" / "nested"
    names = {"tmp": str(tmp_path), "bad_yaml": _bad_yaml(tmp_path), "binary": _binary(tmp_path)}
    argv = [arg.format(**names) for arg in argv]
    with pytest.raises(SystemExit) as exit_info:
        cli.main([argv[0], "--out", str(out), "--quiet", *argv[1:]])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: zcbf-gym " + argv[0]) and "Traceback" not in err
    (line,) = [line for line in err.splitlines() if ": error: " in line]
    assert line.startswith(f"zcbf-gym {argv[0]}: error: ")
    assert re.search(message, line), line
    assert not out.exists() and not out.parent.exists()  # validated before creating --out


@pytest.mark.parametrize("command", ["run", "evaluate", "train"])
def test_unwritable_out_is_refused_before_running(tmp_path, capsys, command) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(SystemExit) as exit_info:
        cli.main([command, "--out", str(blocker / "sub"), "--quiet"])
    assert exit_info.value.code == 2
    assert "is a file, not a directory" in capsys.readouterr().err
    if os.geteuid() != 0:  # root may write anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        with pytest.raises(SystemExit, match="is not writable"):
            cli.main([command, "--out", str(locked / "sub"), "--quiet"])


def test_progress_bar_of_an_early_end_closes_at_the_step_count(tmp_path, capsys) -> None:
    scenario = Scenario(Arena(-4.0, -4.0, 5.0, 5.0), (), (0.0, 0.0, 0.0), ((0.5, 0.0),))
    path = tmp_path / "near.json"
    save_scenario(scenario, path)
    argv = ["run", "--out", str(tmp_path / "o"), "--scenario", str(path), "--policy", "go-to-goal"]
    assert cli.main([*argv, "--filter", "none"]) == 0
    steps = json.loads((tmp_path / "o" / "summary.json").read_text())["steps"]
    assert 0 < steps < 3000
    final = capsys.readouterr().err.replace("\r", "\n").strip().splitlines()[-1]
    assert "100%" in final and f" {steps}/{steps} " in final
