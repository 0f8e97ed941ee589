"""The tracking kernels against the numpy reference: kernel by kernel, and whole runs.

Whole runs feed the same scans to ``LocalPerception(backend="numba")`` and
``backend="numpy"`` and require the same track ids, classes, ages and misses, the same
cluster-to-track ids and cap counts, and every float of the result within 1e-9: synthetic
scenes with a moving robot and moving obstacles (``scripts/perception_report.py``), the
recorded bag, and scans of random ranges that drive the track cap.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.perception import LocalPerception, PerceptionConfig, PerceptionResult
from zcbf_gym.perception.association import associate
from zcbf_gym.perception.kernels import tracking as kernels
from zcbf_gym.perception.motion import MotionEvidence

_REPORT = Path(__file__).resolve().parents[3] / "scripts" / "perception_report.py"
_spec = importlib.util.spec_from_file_location("perception_report", _REPORT)
report = importlib.util.module_from_spec(_spec)
sys.modules.setdefault("perception_report", report)
_spec.loader.exec_module(report)

_FLOATS = ("centers", "semi_axes", "angles", "velocities", "accelerations", "covariances")
_EXACT = ("ids", "is_dynamic", "ages", "missed", "cluster_track_ids", "labels")
_COUNTS = ("n_tracks", "n_dynamic", "n_to_dynamic", "n_to_static")
_CAP_COUNTS = ("n_tracks_capped", "n_detections_capped")


def assert_same_result(compiled: PerceptionResult, reference: PerceptionResult) -> None:
    """Same tracks, classes, ages, ids and counts; floats within 1e-9."""
    for name in _EXACT:
        np.testing.assert_array_equal(getattr(compiled, name), getattr(reference, name), name)
    for name in _COUNTS + _CAP_COUNTS:
        assert compiled.diagnostics[name] == reference.diagnostics[name], name
    for name in _FLOATS:
        np.testing.assert_allclose(
            getattr(compiled, name), getattr(reference, name), rtol=0, atol=1e-9, err_msg=name
        )


def run_both(stamped_scans: list, poses: list, **config: object) -> list[PerceptionResult]:
    """Both backends over the same scans, compared scan by scan; the compiled results."""
    compiled = LocalPerception(PerceptionConfig(backend="numba", **config))
    reference = LocalPerception(PerceptionConfig(backend="numpy", **config))
    results = []
    for k, ((t, scan), pose) in enumerate(zip(stamped_scans, poses, strict=True)):
        result = compiled.update(scan, pose, t)
        assert_same_result(result, reference.update(scan, pose, t))
        results.append(result)
        if k % 10 == 9:  # the horizon the safety filter asks for, state unchanged
            horizon = compiled.predict(10)
            np.testing.assert_allclose(horizon, reference.predict(10), rtol=0, atol=1e-9)
    return results


@pytest.mark.parametrize("seed", range(4))
def test_gated_cost_gives_the_reference_assignment(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, m = rng.integers(0, 12, size=2)
    tracks, detections = rng.uniform(0, 2, (n, 2)), rng.uniform(0, 2, (m, 2))
    expected = associate(tracks, detections, 0.4)
    found = associate(tracks, detections, 0.4, compiled=True)
    for a, b in zip(found, expected, strict=True):
        np.testing.assert_array_equal(a, b)
    if n and m:
        cost = kernels.gated_cost(tracks, detections, 0.4)
        distance = np.hypot(*(tracks[:, None, :] - detections[None, :, :]).transpose(2, 0, 1))
        admissible = distance <= 0.4
        np.testing.assert_array_equal(cost <= 0.4, admissible)
        np.testing.assert_array_equal(cost[admissible], distance[admissible])
        assert np.all(cost[~admissible] == 0.4 * (min(n, m) + 1))


@pytest.mark.parametrize("seed", range(3))
def test_motion_scan_matches_the_reference_evidence_and_votes(seed: int) -> None:
    rng = np.random.default_rng(seed)
    config = PerceptionConfig(motion_min_scans=2, static_confirm_scans=3)
    evidence = {b: MotionEvidence(PerceptionConfig(**{**vars(config), "backend": b}))
                for b in ("numba", "numpy")}  # fmt: skip
    for e in evidence.values():
        e.append(6)
    dynamic = np.zeros(6, dtype=bool)
    n_turned = 0
    for scan in range(80):
        if scan % 17 == 16:  # rows change as in the track table
            keep = rng.random(dynamic.shape[0]) < 0.8
            dynamic = np.concatenate((dynamic[keep], np.zeros(2, dtype=bool)))
            for e in evidence.values():
                e.keep(keep)
                e.append(2)
        rows = np.flatnonzero(rng.random(dynamic.shape[0]) < 0.8)
        r = rows.shape[0]
        jumped = rng.random(r) < 0.05
        measured = rng.random(r) < 0.8
        # Steady movers (rows of even id) and jittering still ones.
        velocity = np.where((rows % 2 == 0)[:, None], [0.4, -0.2], 0.0)
        velocity = velocity + rng.normal(scale=0.05, size=(r, 2))
        root = rng.normal(scale=30.0, size=(r, 2, 2))
        information = root @ root.transpose(0, 2, 1)
        outputs = {
            b: e.scan(rows, jumped, measured, velocity, information, dynamic[rows])
            for b, e in evidence.items()
        }
        for a, b in zip(outputs["numba"], outputs["numpy"], strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
        turned_dynamic, turned_static, _ = outputs["numpy"]
        dynamic[rows[turned_dynamic]] = True
        dynamic[rows[turned_static]] = False
        n_turned += int(turned_dynamic.sum() + turned_static.sum())
        for name in ("moving_votes", "still_votes", "_measured"):
            a, b = getattr(evidence["numba"], name), getattr(evidence["numpy"], name)
            np.testing.assert_array_equal(a, b)
        np.testing.assert_allclose(
            evidence["numba"]._evidence, evidence["numpy"]._evidence, rtol=0, atol=1e-12
        )
    assert n_turned >= 3  # the votes did decide something


def _scene_scans(name: str, seed: int) -> tuple[list, list]:
    scene = report.make_scene(name, seed)
    rng = np.random.default_rng(seed + 1000)
    times = np.arange(0.0, scene.duration + 1e-9, scene.scan_period)
    return [(float(t), scene.raycast(t, rng)[0]) for t in times], [
        scene.robot_pose(t) for t in times
    ]


@pytest.mark.parametrize(("name", "seed"), [("dynamic", 0), ("dynamic", 1), ("crowded", 2)])
def test_backends_agree_over_synthetic_scenes(name: str, seed: int) -> None:
    scans, poses = _scene_scans(name, seed)
    results = run_both(scans, poses)
    assert sum(r.diagnostics["n_to_dynamic"] for r in results) >= 1
    assert max(r.diagnostics["n_dynamic"] for r in results) >= 1


def test_backends_agree_without_velocity_registration_and_with_warm_start() -> None:
    scans, poses = _scene_scans("dynamic", 3)
    results = run_both(scans, poses, velocity_registration=False, ellipse_warm_start=True)
    assert max(r.diagnostics["n_dynamic"] for r in results) >= 1


def _random_scans(rng: np.random.Generator, n_scans: int, max_beams: int) -> list:
    scans = []
    for k in range(n_scans):
        n = int(rng.integers(1, max_beams + 1))
        ranges = rng.uniform(0.0, 6.0, n)
        ranges[rng.random(n) < 0.02] = np.nan
        scans.append((0.1 * k, LaserScan(-np.pi, 2 * np.pi / n, 0.05, 5.0, ranges)))
    return scans


def _check_cap(results: list, max_tracks: int) -> None:
    for r in results:
        assert r.num_tracks <= max_tracks
        refused = int(np.count_nonzero(r.cluster_track_ids == -1))
        assert refused == r.diagnostics["n_detections_capped"]
        seen = set(r.cluster_track_ids[r.cluster_track_ids >= 0].tolist())
        assert seen <= set(r.ids.tolist())
    assert any(r.diagnostics["n_tracks_capped"] for r in results)
    assert any(r.diagnostics["n_detections_capped"] for r in results)


def test_random_scans_keep_the_track_count_capped_in_both_backends() -> None:
    rng = np.random.default_rng(0)
    scans = _random_scans(rng, 120, 600)
    poses = list(rng.uniform(-1, 1, (len(scans), 3)))
    _check_cap(run_both(scans, poses, max_tracks=24), 24)


@pytest.mark.slow  # 300 scans of up to 4000 beams through both backends (~30 s)
def test_random_scans_up_to_4000_beams_keep_the_default_cap() -> None:
    rng = np.random.default_rng(1)
    scans = _random_scans(rng, 300, 4000)
    poses = list(rng.uniform(-1, 1, (len(scans), 3)))
    _check_cap(run_both(scans, poses), PerceptionConfig().max_tracks)


def _bag_scans(real_scans: list, count: int | None) -> tuple[list, list]:
    scans = real_scans[:count]
    # The bag's stamps are ~0.1 s apart; the robot stood still.
    return [(0.1 * k, scan) for k, scan in enumerate(scans)], [np.zeros(3)] * len(scans)


def test_backends_agree_on_the_first_recorded_scans(real_scans: list) -> None:
    results = run_both(*_bag_scans(real_scans, 150))
    assert max(r.diagnostics["n_dynamic"] for r in results) >= 1


@pytest.mark.slow  # 1265 recorded scans through both backends (~30 s)
def test_backends_agree_on_every_recorded_scan(real_scans: list) -> None:
    results = run_both(*_bag_scans(real_scans, None))
    assert sum(r.diagnostics["n_to_dynamic"] for r in results) >= 10
