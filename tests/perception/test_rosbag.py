"""The bag reader and the whole pipeline on the recorded scans (people walking past)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from support.shared_data import require_recording

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.perception import LocalPerception, read_laser_scans

BAG = (
    Path(__file__).resolve().parents[2]
    / ".."
    / "shared"
    / "data"
    / ("demo_stationary_simple_environment.bag")
)


@pytest.fixture(scope="module")
def stamped_scans() -> list[tuple[float, LaserScan]]:
    """All (timestamp, scan) pairs of the recorded bag; skip (or fail under CI) without it."""
    require_recording(BAG)
    return list(read_laser_scans(BAG))


def test_reads_every_scan_with_increasing_stamps(stamped_scans: list) -> None:
    assert len(stamped_scans) == 1265
    stamps = np.array([t for t, _ in stamped_scans])
    assert np.all(np.diff(stamps) > 0)
    assert np.median(np.diff(stamps)) == pytest.approx(0.1, abs=0.005)
    scan = stamped_scans[0][1]
    assert scan.num_beams == 512
    assert scan.angle_min == pytest.approx(-np.pi / 2, abs=1e-6)
    assert scan.range_max == pytest.approx(5.6, abs=1e-6)


def test_bad_topic_and_missing_file_are_reported(stamped_scans: list) -> None:
    with pytest.raises(ValueError, match="/scan"):
        next(read_laser_scans(BAG, topic="/nope"))
    with pytest.raises(FileNotFoundError):
        next(read_laser_scans(BAG.with_name("absent.bag")))


def test_missing_rosbags_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)
    with pytest.raises(ImportError, match=r"pip install rosbags"):
        next(read_laser_scans("whatever.bag"))


@pytest.fixture(scope="module")
def replay(stamped_scans: list) -> list:
    """The pipeline's results over every scan, robot standing at the origin."""
    perception = LocalPerception()
    pose = np.zeros(3)
    return [perception.update(scan, pose, t) for t, scan in stamped_scans]


@pytest.mark.slow  # replays 1265 scans (~5-8 s)
def test_pipeline_runs_over_all_scans_and_counts_dropped_readings(replay: list) -> None:
    assert len(replay) == 1265
    dropped = np.array([r.diagnostics["n_dropped"] for r in replay])
    nan = np.array([r.diagnostics["n_nan"] for r in replay])
    inf = np.array([r.diagnostics["n_inf"] for r in replay])
    assert np.all(dropped >= nan + inf)
    # README: about 66 % of readings are +inf and about 0.7 % NaN.
    assert inf.sum() / (512 * 1265) == pytest.approx(0.66, abs=0.05)
    assert nan.sum() / (512 * 1265) == pytest.approx(0.007, abs=0.005)
    ids = np.concatenate([r.ids for r in replay])
    assert ids.min() >= 0


@pytest.mark.slow  # replays 1265 scans (~5-8 s)
def test_walls_stay_static(replay: list) -> None:
    # Wall chunks are the long ellipses (a >= 0.3 m: chunks are 0.5-1 m of wall, see
    # PerceptionConfig.max_segment_length); a person's visible outline is shorter.
    frames = static = 0
    for r in replay:
        wall = r.semi_axes[:, 0] >= 0.3
        frames += int(wall.sum())
        static += int((wall & ~r.is_dynamic).sum())
    assert frames > 1000
    assert static / frames >= 0.98


@pytest.mark.slow  # replays 1265 scans (~5-8 s)
def test_people_are_tracked_as_dynamic_at_walking_speed(replay: list) -> None:
    speeds: dict[int, list[float]] = {}
    for r in replay:
        seen = r.is_dynamic & (r.missed == 0)
        for track_id, velocity in zip(r.ids[seen], r.velocities[seen], strict=True):
            speeds.setdefault(int(track_id), []).append(float(np.hypot(*velocity)))
    walkers = {k: np.median(v) for k, v in speeds.items() if len(v) >= 20}  # >= 2 s dynamic
    assert len(walkers) >= 10
    typical = np.array(list(walkers.values()))
    assert np.mean((typical >= 0.3) & (typical <= 2.0)) >= 0.9
