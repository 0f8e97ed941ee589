"""Replaying recordings: per-scan rows, the summary, the figures, the filtered command."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from support.bag_writer import BagWriter
from support.shared_data import require_recording

from zcbf_gym.common import ROBOT_PRESETS
from zcbf_gym.evaluation.replay import replay

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"


def _circle_scan(pose: np.ndarray, centre: np.ndarray, radius: float, n: int = 180) -> np.ndarray:
    """Ranges of a full-turn scan (beam 0 at -pi) from ``pose`` to one disc."""
    angles = -math.pi + np.arange(n) * 2 * math.pi / n + pose[2]
    d = np.column_stack((np.cos(angles), np.sin(angles)))
    rel = centre - pose[:2]
    proj = d @ rel
    disc = proj**2 - (rel @ rel - radius**2)
    hit = proj - np.sqrt(np.maximum(disc, 0.0))
    return np.where((disc >= 0) & (hit > 0), hit, np.inf)


@pytest.fixture
def moving_robot_bag(tmp_path: Path) -> Path:
    """A robot driving at 0.5 m/s past a fixed disc, its pose on /tf."""
    writer = BagWriter()
    writer.transform(0.0, "base_link", "laser", (0.0, 0.0, 0.0), static=True)
    centre = np.array([2.0, 1.0])
    for k in range(41):
        writer.transform(k * 0.1, "odom", "base_link", (0.05 * k, 0.0, 0.0))
    for k in range(40):
        stamp = k * 0.1 + 0.05
        writer.scan(stamp, _circle_scan(np.array([0.5 * stamp, 0.0, 0.0]), centre, 0.3))
    return writer.write(tmp_path / "drive.bag")


def test_a_static_disc_seen_from_a_moving_robot_stays_one_static_track(
    moving_robot_bag: Path, tmp_path: Path
) -> None:
    report = replay(moving_robot_bag, tmp_path / "out", figures=False)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary == report.summary
    assert summary["scans"] == 40 and summary["poses"] == "recorded"
    assert summary["dynamic_track_frames"] == 0
    with (tmp_path / "out" / "scans.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 40
    assert {row["n_tracks"] for row in rows} == {"1"}


def test_a_filtered_command_is_recorded_and_the_figures_are_written(
    moving_robot_bag: Path, tmp_path: Path
) -> None:
    pytest.importorskip("matplotlib")
    robot = ROBOT_PRESETS["turtlebot3_burger"]
    report = replay(
        moving_robot_bag, tmp_path, robot=robot, command=(0.2, 0.0), max_scans=10, frames=5
    )
    assert report.summary["scans"] == 10
    assert all(row["filter_mode"] == "goal-seeking" for row in report.rows)
    assert all(row["v"] == pytest.approx(0.2) for row in report.rows)
    assert (tmp_path / "tracks.png").stat().st_size > 0
    assert (tmp_path / "tracks.gif").stat().st_size > 0


def test_bad_arguments_are_named(moving_robot_bag: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="max_scans"):
        replay(moving_robot_bag, tmp_path, max_scans=0)
    with pytest.raises(TypeError, match=r"max_scans must be an int >= 1, got True"):
        replay(moving_robot_bag, tmp_path, max_scans=True)
    with pytest.raises(ValueError, match="robot"):
        replay(moving_robot_bag, tmp_path, command=(0.1, 0.0))


def test_the_stationary_bag_replays_at_the_default_pose(tmp_path: Path) -> None:
    bag = DATA / "demo_stationary_simple_environment.bag"
    require_recording(bag)
    report = replay(bag, tmp_path, max_scans=60, figures=False)
    assert report.summary["poses"] == "default"
    assert report.summary["scans"] == 60
    assert report.summary["track_frames"] > 0


def test_replay_command_writes_the_summary_and_names_bad_input(
    moving_robot_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    from zcbf_gym.cli import main

    out = tmp_path / "cli"
    assert main(["replay", str(moving_robot_bag), "--out", str(out), "--no-figures"]) == 0
    assert json.loads(capsys.readouterr().out)["scans"] == 40
    assert (out / "scans.csv").exists()
    with pytest.raises(SystemExit) as exit_info:
        main(["replay", str(tmp_path / "absent.bag"), "--out", str(out)])
    assert exit_info.value.code == 2
    assert "zcbf-gym replay: error: no recording at" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        main(["replay", str(moving_robot_bag), "--command", "fast"])
    assert exit_info.value.code == 2


def test_the_config_follows_the_recording(moving_robot_bag: Path, tmp_path: Path) -> None:
    from zcbf_gym.evaluation.replay import recording_config
    from zcbf_gym.perception.config import RECORDED_POSE_ERROR, PerceptionConfig
    from zcbf_gym.perception.readers import read_recording

    scans = list(read_recording(moving_robot_bag))
    config = recording_config(scans, any_pose=True, backend="numpy")
    assert config.scan_period == pytest.approx(0.1)
    assert config.backend == "numpy"
    assert config.pose_jitter == RECORDED_POSE_ERROR["pose_jitter"]
    # Without recorded poses and at 10 Hz: the defaults.
    plain = recording_config(scans, any_pose=False)
    assert plain.scan_period == pytest.approx(0.1)
    assert replace(plain, scan_period=0.1) == PerceptionConfig.for_scan_period(0.1)
