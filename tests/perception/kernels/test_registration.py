"""Compiled reference scans and registration against the numpy reference.

The kernels (``zcbf_gym.perception.kernels.registration``) must give what
``ReferenceScans.measure`` gives with ``backend="numpy"``: every output of every scan, over
whole runs (synthetic scenes, the recorded bag, random-point scans with hundreds of
tracks), to 1e-9. The pieces are checked on their own too: the grid nearest neighbour
against ``cKDTree`` and the stored outline against ``registration.outline_normals``.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.perception import LocalPerception, PerceptionConfig, read_laser_scans
from zcbf_gym.perception.kernels import registration as kernels
from zcbf_gym.perception.registration import outline_normals, reference_table

_ROOT = Path(__file__).resolve().parents[3]
BAG = _ROOT / ".." / "shared" / "data" / "demo_stationary_simple_environment.bag"
_REPORT = _ROOT / "scripts" / "perception_report.py"
_spec = importlib.util.spec_from_file_location("perception_report", _REPORT)
report = importlib.util.module_from_spec(_spec)
sys.modules.setdefault("perception_report", report)
_spec.loader.exec_module(report)


def _ring(capacity: int) -> tuple[np.ndarray, ...]:
    return (
        np.zeros((1, capacity, 6)),
        np.zeros(1, dtype=np.int64),
        np.zeros((1, 5)),
        np.zeros((1, kernels.GRID**2 + 1), dtype=np.int64),
        np.zeros((1, capacity), dtype=np.int64),
    )


def test_stored_outline_is_the_reference_table() -> None:
    rng = np.random.default_rng(0)
    for m in (1, 2, 5, 40, 300):
        points = rng.normal(size=(m, 2))
        labels = np.repeat(rng.integers(-1, 6, size=m), rng.integers(1, 5, size=m))[:m]
        ring = _ring(m)
        kernels.store_reference(points, labels, 0, *ring)
        table = reference_table(points, labels, outline_normals(points, labels))
        count = int(ring[1][0])
        assert count == table.shape[0] == np.count_nonzero(labels >= 0)
        stored = ring[0][0, :count]
        np.testing.assert_array_equal(stored[:, :4], table[:, :4])
        np.testing.assert_array_equal(stored[:, 4], table[:, 10])
        np.testing.assert_array_equal(stored[:, 5], table[:, 11])


@pytest.mark.parametrize("seed", range(4))
def test_grid_nearest_neighbour_is_the_trees(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for trial in range(40):
        m = int(rng.integers(1, 400))
        # From a cluster of millimetres to a scan of tens of metres, a line or a cloud.
        scale = rng.uniform(0.005, 20.0)
        points = rng.uniform(-1.0, 1.0, size=(m, 2)) * scale
        if trial % 3 == 0:
            points[:, 1] = 0.3 * points[:, 0]
        ring = _ring(m)
        kernels.store_reference(points, np.zeros(m, dtype=np.int64), 0, *ring)
        table, count, grid, start, cells = (part[0] for part in ring)
        queries = rng.uniform(-2.0, 2.0, size=(60, 2)) * scale  # some outside the grid
        offset = 1e6 * (trial % 3)
        shift = np.array([offset, 0.0])
        want = cKDTree(points + shift).query(queries + shift)[1]
        got = [
            kernels.nearest(table, count, grid, start, cells, x + offset, y, offset)
            for x, y in queries
        ]
        assert got == want.tolist()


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
    if not BAG.is_file():
        reason = f"recorded scans not available: {BAG} is missing"
        if os.environ.get("CI"):
            pytest.fail(f"{reason} (CI is set, so this is an error)")
        pytest.skip(reason)
    return [(t, scan, np.zeros(3)) for t, scan in read_laser_scans(BAG)]


def test_backends_agree_on_the_first_recorded_scans(bag_scans: list) -> None:
    assert _assert_backends_agree(bag_scans[:150]) > 500


@pytest.mark.slow  # both backends over 1265 scans (~20 s)
def test_backends_agree_on_every_recorded_scan(bag_scans: list) -> None:
    assert _assert_backends_agree(bag_scans) > 5000
