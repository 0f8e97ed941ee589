"""Compiled reference scans and registration against the numpy reference.

The kernels (``zcbf_gym.perception.kernels.registration``) must give what
``ReferenceScans.measure`` gives with ``backend="numpy"``: every output of every scan, over
whole runs (synthetic scenes, the recorded bag, random-point scans with hundreds of
tracks), to 1e-9.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
from support.shared_data import require_recording

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.perception import LocalPerception, PerceptionConfig, read_laser_scans
from zcbf_gym.perception.reference_scans import ReferenceScans

_ROOT = Path(__file__).resolve().parents[3]
BAG = _ROOT / ".." / "shared" / "data" / "demo_stationary_simple_environment.bag"
_REPORT = _ROOT / "scripts" / "perception_report.py"
_spec = importlib.util.spec_from_file_location("perception_report", _REPORT)
report = importlib.util.module_from_spec(_spec)
sys.modules.setdefault("perception_report", report)
_spec.loader.exec_module(report)


def _measurements(config: PerceptionConfig, scans: list) -> list[tuple[np.ndarray, ...]]:
    """Every ``ReferenceScans.measure`` output over ``(time, scan, pose)`` scans."""
    perception = LocalPerception(config)
    references = perception._tracks.references
    measure, out = references.measure, []

    def recorded(*args: object) -> tuple[np.ndarray, ...]:
        result = measure(*args)
        out.append(tuple(np.array(part, copy=True) for part in result))
        return result

    references.measure = recorded
    for time, scan, pose in scans:
        perception.update(scan, pose, time)
    # Each backend ran its own code: the numpy one keeps the scans, the compiled one its ring.
    kept_surfaces = any(surface is not None for surface in references._surfaces)
    assert kept_surfaces == (config.backend == "numpy")
    if config.backend == "numba":
        assert references._ring_count.sum() > 0
    return out


def _assert_backends_agree(scans: list, **config: object) -> int:
    """Both backends' measurements over ``scans`` (bool outputs equal, floats to 1e-9);
    returns how many evidence velocities were measured."""
    reference = _measurements(PerceptionConfig(backend="numpy", **config), scans)
    compiled = _measurements(PerceptionConfig(backend="numba", **config), scans)
    assert len(reference) == len(compiled) == len(scans)
    for scan, (want, got) in enumerate(zip(reference, compiled, strict=True)):
        for name, a, b in zip(_OUTPUTS, want, got, strict=True):
            assert a.shape == b.shape and a.dtype == b.dtype, (scan, name)
            if a.dtype == bool:
                np.testing.assert_array_equal(b, a, err_msg=f"scan {scan}: {name}")
            else:
                np.testing.assert_allclose(
                    b, a, rtol=1e-9, atol=1e-9, err_msg=f"scan {scan}: {name}"
                )
    return sum(int(parts[2].sum()) for parts in reference)


_OUTPUTS = ("velocity", "information", "measured", "kalman velocity", "covariance", "registered")


def _scene_scans(name: str, seed: int, n_scans: int) -> list:
    scene = report.make_scene(name, seed)
    rng = np.random.default_rng(seed)
    times = np.arange(n_scans) * scene.scan_period
    return [(float(t), scene.raycast(t, rng)[0], scene.robot_pose(t)) for t in times]


@pytest.mark.parametrize(("name", "seed"), [("static", 0), ("dynamic", 1), ("crowded", 2)])
def test_backends_agree_on_synthetic_scenes(name: str, seed: int) -> None:
    assert _assert_backends_agree(_scene_scans(name, seed, 60)) > 200


def test_backends_agree_when_the_ring_grows(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(ReferenceScans, "INITIAL_CAPACITY", 8)  # grown at the first scan
    assert _assert_backends_agree(_scene_scans("dynamic", 3, 30)) > 100


def test_backends_agree_on_random_points_with_hundreds_of_tracks() -> None:
    # Every point its own cluster (min_points 1, short neighbour distance): ~300 tracks,
    # drifting a few millimetres a scan so that most stay matched.
    rng = np.random.default_rng(5)
    ranges = rng.uniform(0.3, 3.4, size=360)
    scans = []
    for k in range(12):
        ranges = np.clip(ranges + rng.normal(0.0, 0.004, size=360), 0.2, 3.45)
        scan = LaserScan(-np.pi, 2 * np.pi / 360, 0.12, 3.5, ranges)
        scans.append((0.1 * k, scan, np.zeros(3)))
    config = {"min_points": 1, "neighbour_distance": 0.01}
    assert _assert_backends_agree(scans, **config) > 1000


@pytest.fixture(scope="module")
def bag_scans() -> list:
    """The recorded bag's ``(time, scan, pose)``; skip (or fail under CI) without it."""
    require_recording(BAG)
    return [(t, scan, np.zeros(3)) for t, scan in read_laser_scans(BAG)]


def test_backends_agree_on_the_first_recorded_scans(bag_scans: list) -> None:
    assert _assert_backends_agree(bag_scans[:150]) > 500


@pytest.mark.slow  # both backends over 1265 scans (~20 s)
def test_backends_agree_on_every_recorded_scan(bag_scans: list) -> None:
    assert _assert_backends_agree(bag_scans) > 5000
