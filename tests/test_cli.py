"""The zcbf-gym command: a short episode into tmp_path, its files and summary."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from zcbf_gym import cli


def test_run_writes_picture_gif_and_summary(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    status = cli.main(
        [
            "run",
            "--scenario",
            "paper-static-1",
            "--out",
            str(tmp_path),
            "--gif",
            "--seed",
            "3",
            "--max-steps",
            "15",
        ]
    )
    assert status == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["steps"] == 15 and summary["truncated"] and not summary["terminated"]
    assert summary["time"] == pytest.approx(1.5)
    assert summary["scenario"] == "paper-static-1" and summary["seed"] == 3
    assert summary["goals_reached"] == 0 and summary["collisions"] == 0
    assert summary["min_clearance"] > 0.0
    with Image.open(tmp_path / "paper-static-1.png") as picture:
        assert picture.size[0] > 100
    with Image.open(tmp_path / "paper-static-1.gif") as gif:
        assert gif.n_frames == 16  # the reset frame and one per step
    assert "paper-static-1: 15 steps" in capsys.readouterr().out


def test_go_to_goal_policy_reaches_an_open_goal(tmp_path: Path) -> None:
    from zcbf_gym.envs.scenario import Arena, Scenario

    scenario = Scenario(Arena(-1.0, -2.0, 3.0, 2.0), (), (0.0, 0.0, 3.0), ((1.5, 1.0),))
    path = tmp_path / "open.json"
    from zcbf_gym.envs.scenario_io import save_scenario

    save_scenario(scenario, path)
    assert cli.main(["run", "--scenario", str(path), "--out", str(tmp_path / "o")]) == 0
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["success"] and summary["goals_reached"] == 1
    assert (tmp_path / "o" / "open.png").exists() and not (tmp_path / "o" / "open.gif").exists()


def test_policies_are_pluggable(tmp_path: Path) -> None:
    calls = []

    def standing_still(env):
        def policy(observation, info):
            calls.append(info["time"])
            return np.zeros(2, dtype=np.float32)

        return policy

    cli.register_policy("still", standing_still)
    try:
        cli.main(
            [
                "run",
                "--scenario",
                "paper-static-1",
                "--out",
                str(tmp_path),
                "--policy",
                "still",
                "--max-steps",
                "4",
            ]
        )
    finally:
        del cli.POLICIES["still"]
    assert calls == pytest.approx([0.0, 0.1, 0.2, 0.3])
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["policy"] == "still" and summary["return"] < 0.0  # time cost only


def test_bad_command_lines_exit(tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        cli.main(["run", "--policy", "nope", "--out", str(tmp_path)])
    with pytest.raises(SystemExit):
        cli.main(["fly"])
