"""Deskewing: the beams of a sweep taken while the sensor drives and turns land on the
walls they hit, with the pose given at the newest beam or at beam 0."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.perception import LocalPerception, PerceptionConfig
from zcbf_gym.perception.deskew import first_beam_offset, sensor_rates

HALF = 3.0  # the room's walls are x = +-3 m and y = +-3 m
BEAMS = 360
SWEEP = 0.2  # [s], an LDS-01 at 5 Hz
RATES = np.array([0.8, 0.6, 2.0])  # 1 m/s, 2 rad/s: fast_diff_drive at its limits


def _pose(t: float) -> np.ndarray:
    return np.array([0.2, -0.1, 0.3]) + RATES * t


def _room_scan(t_last: float) -> LaserScan:
    """A sweep ending at ``t_last`` [s], each beam cast from the pose at its instant."""
    increment = SWEEP / BEAMS
    ranges = np.empty(BEAMS)
    for i in range(BEAMS):
        x, y, theta = _pose(t_last - (BEAMS - 1 - i) * increment)
        phi = theta + 2.0 * math.pi * i / BEAMS
        c, s = math.cos(phi), math.sin(phi)
        hits = [(math.copysign(HALF, c) - x) / c if abs(c) > 1e-12 else math.inf]
        hits.append((math.copysign(HALF, s) - y) / s if abs(s) > 1e-12 else math.inf)
        ranges[i] = min(hits)
    return LaserScan(0.0, 2.0 * math.pi / BEAMS, 0.05, 10.0, ranges, increment, SWEEP)


def _wall_error(points: np.ndarray) -> float:
    """Largest distance [m] of the points from the room's walls."""
    return float(np.abs(np.max(np.abs(points), axis=1) - HALF).max())


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("pose_beam", ["last", "first"])
def test_a_skewed_sweep_lands_on_the_walls(backend: str, pose_beam: str) -> None:
    # The first scan has no motion to deskew with; the second one lands on the walls.
    offset = 0.0 if pose_beam == "last" else -(BEAMS - 1) * SWEEP / BEAMS
    results = {}
    for deskew in (False, True):
        config = PerceptionConfig(backend=backend, deskew=deskew, pose_beam=pose_beam)
        perception = LocalPerception(config)
        for t in (SWEEP, 2 * SWEEP):
            pose_time = t + offset
            result = perception.update(_room_scan(t), _pose(pose_time), pose_time)
        results[deskew] = result
    assert _wall_error(results[True].points) < 0.02  # first order in the sweep
    assert _wall_error(results[False].points) > 0.5  # 0.4 rad at up to 4 m


def test_rates_and_offsets() -> None:
    rates = sensor_rates(np.array([1.0, 2.0, 3.1]), np.array([0.9, 2.0, -3.1]), 0.1)
    assert rates is not None
    np.testing.assert_allclose(rates, [1.0, 0.0, (6.2 - 2 * math.pi) / 0.1])  # across pi
    assert sensor_rates(np.zeros(3), None, 0.1) is None
    assert sensor_rates(np.zeros(3), np.zeros(3), 0.0) is None
    scan = LaserScan(0.0, 0.1, 0.1, 5.0, np.ones(11), time_increment=0.01)
    assert first_beam_offset(scan, "first") == 0.0
    assert first_beam_offset(scan, "last") == pytest.approx(-0.1)


def test_pose_beam_is_validated() -> None:
    with pytest.raises(ValueError, match="pose_beam"):
        PerceptionConfig(pose_beam="middle")
    with pytest.raises(TypeError, match="pose_beam"):
        PerceptionConfig(pose_beam=1)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="deskew"):
        PerceptionConfig(deskew=1)  # type: ignore[arg-type]
