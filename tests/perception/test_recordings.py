"""Static/dynamic classification on a moving robot with real, SLAM-corrected poses.

The CARMEN logs of the shared data (freiburg-079: 360 beams at ~4 Hz, the robot at up to
1.2 m/s and 1 rad/s; aces: 180 beams at ~0.5 Hz) show static buildings: what turns
dynamic there is wall chunks misread on the pose error, or a person walking by.
"""

from __future__ import annotations

import itertools
import warnings
from pathlib import Path

import numpy as np
import pytest
from support.shared_data import require_recording

from zcbf_gym.perception import LocalPerception
from zcbf_gym.perception.config import RECORDED_POSE_ERROR, PerceptionConfig
from zcbf_gym.perception.readers import read_recording
from zcbf_gym.perception.recording import RecordedScan

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "carmen"


def _scans(name: str, limit: int | None) -> list[RecordedScan]:
    path = DATA / name
    require_recording(path)
    return list(itertools.islice(read_recording(path), limit))


def _config(scans: list[RecordedScan], **overrides: object) -> PerceptionConfig:
    period = float(np.median(np.diff([s.stamp for s in scans])))
    return PerceptionConfig.for_scan_period(period, **{**RECORDED_POSE_ERROR, **overrides})


def _run(scans: list[RecordedScan], config: PerceptionConfig) -> tuple[float, list]:
    """Share of dynamic track-frames and the per-scan (ids, classes, labels)."""
    perception = LocalPerception(config)
    tracks = dynamic = 0
    frames = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for recorded in scans:
            result = perception.update(recorded.scan, recorded.pose, recorded.stamp)
            tracks += result.num_tracks
            dynamic += int(result.is_dynamic.sum())
            frames.append((result.ids, result.is_dynamic, result.labels, result.ellipses))
    # The logs have gaps of several periods: the perception says so once, not per scan.
    assert len(caught) <= 1
    return dynamic / tracks, frames


def test_aces_building_stays_static_and_the_backends_agree() -> None:
    scans = _scans("aces-corrected.log.gz", None)
    share, frames = _run(scans, _config(scans))
    assert share <= 0.01
    _assert_same(frames, _run(scans, _config(scans, backend="numpy"))[1])


def _assert_same(frames: list, reference: list) -> None:
    for (ids, dynamic, labels, ellipses), (ids_r, dynamic_r, labels_r, ellipses_r) in zip(
        frames, reference, strict=True
    ):
        np.testing.assert_array_equal(ids, ids_r)
        np.testing.assert_array_equal(dynamic, dynamic_r)
        np.testing.assert_array_equal(labels, labels_r)
        np.testing.assert_allclose(ellipses, ellipses_r, rtol=0, atol=1e-9)


def test_freiburg_walls_stay_static_with_the_pose_error_term() -> None:
    scans = _scans("freiburg-079-corrected.log.gz", 400)
    share, frames = _run(scans, _config(scans))
    # 4 Hz: motion_span 2, so the evidence spans differ between tracks (and backends agree).
    _assert_same(frames, _run(scans, _config(scans, backend="numpy"))[1])
    assert share <= 0.01
    # The registration alone (no free-space evidence): measured 0.33 % against 9.7 %, the
    # pose error terms are what keeps the walls static.
    alone = {"free_space": None}
    registration, _ = _run(scans, _config(scans, **alone))
    without, _ = _run(scans, _config(scans, **alone, **dict.fromkeys(RECORDED_POSE_ERROR, 0.0)))
    assert registration < 0.1 * without
    # With it, its veto keeps most of them static even without the terms (measured 1.6 %).
    without_terms, _ = _run(scans, _config(scans, **dict.fromkeys(RECORDED_POSE_ERROR, 0.0)))
    assert without_terms < 0.25 * without


@pytest.mark.slow
def test_freiburg_first_2000_scans_mostly_static() -> None:
    # Measured 0.85 % (16 % without the pose error terms; the report's "real recordings").
    scans = _scans("freiburg-079-corrected.log.gz", 2000)
    share, _ = _run(scans, _config(scans))
    assert share <= 0.01
