"""The CARMEN log reader, on small written logs and on the shared real logs."""

from __future__ import annotations

import gzip
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from support.shared_data import require_recording

from zcbf_gym.perception.carmen import read_carmen_log
from zcbf_gym.perception.readers import read_recording

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "carmen"


def _line(ranges: list[float], pose: tuple, odom: tuple, stamp: float) -> str:
    numbers = " ".join(str(v) for v in (*ranges, *pose, *odom))
    return f"FLASER {len(ranges)} {numbers} {stamp} host {stamp}\n"


def _write(path: Path, lines: list[str]) -> Path:
    with gzip.open(path, "wt") as handle:
        handle.write("# a comment\nPARAM robot_use_laser on nohost 0\nODOM 0 0 0 0 0 0 0 h 0\n")
        handle.writelines(lines)
    return path


def test_flaser_lines_become_scans_with_pose_stamp_and_front_facing_beams(tmp_path: Path) -> None:
    path = _write(
        tmp_path / "small.log.gz",
        [
            _line([1.0, 2.0, 50.0, 3.0], (1.0, 2.0, 0.5), (9.0, 9.0, 0.0), 10.0),
            _line([1.5, 2.5, 3.5, 81.91], (1.1, 2.0, 0.5), (9.1, 9.0, 0.0), 10.5),
        ],
    )
    scans = list(read_recording(path))
    assert [s.stamp for s in scans] == [10.0, 10.5]
    first = scans[0]
    assert first.frame_id == "laser"
    np.testing.assert_allclose(first.pose, [1.0, 2.0, 0.5])
    assert first.scan.angle_min == -math.pi / 2
    assert first.scan.angle_increment == pytest.approx(math.pi / 4)
    # No-return codes lie above range_max, so ROS consumers drop them.
    np.testing.assert_array_equal(first.scan.valid_mask(), [True, True, False, True])
    odometry = list(read_carmen_log(path, pose_source="odometry"))
    np.testing.assert_allclose(odometry[1].pose, [9.1, 9.0, 0.0])


def test_lines_whose_time_steps_back_are_skipped_with_a_warning(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    pose = (0.0, 0.0, 0.0)
    path = _write(
        tmp_path / "back.log.gz",
        [_line([1.0], pose, pose, t) for t in (1.0, 2.0, 1.5, 3.0)],
    )
    with caplog.at_level("WARNING"):
        stamps = [s.stamp for s in read_carmen_log(path)]
    assert stamps == [1.0, 2.0, 3.0]
    assert "skipped 1 FLASER" in caplog.text


def test_malformed_lines_and_bad_arguments_are_named(tmp_path: Path) -> None:
    path = _write(tmp_path / "bad.log.gz", ["FLASER 3 1.0 2.0\n"])
    with pytest.raises(ValueError, match=r"bad.log.gz:4: malformed FLASER"):
        list(read_carmen_log(path))
    with pytest.raises(ValueError, match="pose_source"):
        list(read_carmen_log(path, pose_source="gps"))
    with pytest.raises(ValueError, match="range_max"):
        list(read_carmen_log(path, range_max=-1.0))
    with pytest.raises(FileNotFoundError):
        list(read_carmen_log(tmp_path / "absent.log"))
    with pytest.raises(ValueError, match="not a recording"):
        read_recording(_write(tmp_path / "x.txt", []))


@pytest.mark.parametrize(("name", "count", "beams"), [("aces", 440, 180)])
def test_shared_log_reads_whole(name: str, count: int, beams: int) -> None:
    path = DATA / f"{name}-corrected.log.gz"
    require_recording(path)
    scans = list(read_recording(path))
    assert len(scans) == count
    assert {s.scan.num_beams for s in scans} == {beams}
    stamps = np.array([s.stamp for s in scans])
    assert np.all(np.diff(stamps) >= 0)
    # Consecutive scans overlap under the corrected poses: the beam angles are right.
    from scipy.spatial import cKDTree

    gaps = []
    for previous, current in itertools.pairwise(scans[:51]):
        a = previous.scan.to_points(previous.pose)
        b = current.scan.to_points(current.pose)
        gaps.append(np.median(cKDTree(a).query(b)[0]))
    assert np.median(gaps) < 0.1
