"""Stale scans and odometry jumps: detection (SensorMonitor) and the filter's reaction."""

from __future__ import annotations

import numpy as np
import pytest

from zcbf_gym.common import ROBOT_PRESETS, LaserScan
from zcbf_gym.control.config import FilterConfig
from zcbf_gym.control.filter import SafetyFilter
from zcbf_gym.control.filter_diagnostics import FILTER_STATUSES
from zcbf_gym.control.sensor_faults import SensorMonitor

ROBOT = ROBOT_PRESETS["turtlebot3_burger"]
DT = 0.1
ANGLES = np.arange(360) * 2 * np.pi / 360


def wall_scan(distance: float) -> LaserScan:
    """A wall at ``distance`` [m] ahead (x = distance), seen over +-60 degrees."""
    with np.errstate(divide="ignore"):
        ranges = np.where(np.cos(ANGLES) > 0.5, distance / np.cos(ANGLES), np.inf)
    return LaserScan(0.0, 2 * np.pi / 360, 0.12, 3.5, ranges)


def test_monitor_tells_fresh_repeated_late_dropped_and_jumped_inputs() -> None:
    monitor = SensorMonitor(0.22, 2.84, (0.1, 0.2))
    pose, scan = np.zeros(3), wall_scan(1.0)
    assert monitor.check(scan, 0.0, pose, 0.0) == (True, 0.0, False)
    assert monitor.check(scan, 0.1, pose, 0.1)[:2] == (False, pytest.approx(0.1))  # same object
    assert not monitor.check(wall_scan(1.0), 0.0, pose, 0.2).fresh  # same stamp
    assert not monitor.check(None, 0.3, pose, 0.3).fresh
    dropout = LaserScan(0.0, 2 * np.pi / 360, 0.12, 3.5, np.full(360, np.nan))
    assert monitor.check(dropout, 0.4, pose, 0.4)[:2] == (False, pytest.approx(0.4))
    late = monitor.check(wall_scan(1.0), 0.3, pose, 0.5)
    assert late.fresh and late.scan_age == pytest.approx(0.2)
    # 0.022 m reachable in 0.1 s plus the 0.1 m margin: 0.1 m passes, 0.3 m is a jump.
    assert not monitor.check(None, 0.3, np.array([0.1, 0.0, 0.0]), 0.6).pose_jump
    assert monitor.check(None, 0.3, np.array([0.4, 0.0, 0.0]), 0.7).pose_jump
    assert monitor.check(None, 0.3, np.array([0.4, 0.0, 0.9]), 0.8).pose_jump  # 0.9 rad
    assert not monitor.check(None, 0.3, np.array([0.4, 0.0, 0.9]), 0.9).pose_jump


def _filter(config: FilterConfig | None = None) -> SafetyFilter:
    return SafetyFilter(ROBOT, config, "cbf-all")


def test_a_repeated_scan_is_held_then_braked_after_max_scan_age() -> None:
    filt, scan, pose = _filter(FilterConfig(max_scan_age=0.35)), wall_scan(0.5), np.zeros(3)
    u_nom = np.array([ROBOT.v_max, 0.0])
    u_fresh, fresh = filt.filter(u_nom, scan, pose, 100.0)
    assert fresh.status == "ok" and fresh.scan_age == 0.0 and fresh.n_tracks >= 1
    statuses = []
    for k in range(1, 6):
        u, diag = filt.filter(u_nom, scan, pose, 100.0 + k * DT)
        statuses.append(diag.status)
        if diag.status == "stale-scan-hold":  # the same wall, held: the same answer
            np.testing.assert_allclose(u, u_fresh, atol=1e-9)
            assert diag.n_tracks == fresh.n_tracks
        else:
            np.testing.assert_array_equal(u, np.zeros(2))
        assert diag.scan_age == pytest.approx(k * DT)
    assert statuses == ["stale-scan-hold"] * 3 + ["stale-scan-brake"] * 2
    _, diag = filt.filter(u_nom, wall_scan(0.5), pose, 100.6)  # a new scan: back to normal
    assert diag.status == "ok" and diag.scan_age == 0.0
    assert set(statuses) <= set(FILTER_STATUSES)


def test_late_missing_and_first_scans() -> None:
    filt, pose, u_nom = _filter(), np.zeros(3), np.array([0.1, 0.0])
    u, diag = filt.filter(u_nom, None, pose, 0.0)  # nothing seen yet: brake
    assert diag.status == "stale-scan-brake" and np.all(u == 0) and diag.scan_age == np.inf
    _, diag = filt.filter(u_nom, wall_scan(2.0), pose, 1.0, scan_time=0.8)
    assert diag.status == "stale-scan-hold" and diag.scan_age == pytest.approx(0.2)
    u, diag = filt.filter(u_nom, wall_scan(2.0), pose, 2.0, scan_time=1.4)
    assert diag.status == "stale-scan-brake" and np.all(u == 0)
    with pytest.raises(ValueError, match="scan_time"):
        filt.filter(u_nom, wall_scan(2.0), pose, 3.0, scan_time=3.5)
    with pytest.raises(TypeError, match="scan"):
        filt.filter(u_nom, "scan", pose, 3.0)


def test_an_odometry_jump_brakes_and_forgets_the_tracks() -> None:
    filt, u_nom = _filter(), np.array([0.1, 0.0])
    resets = []
    reset = filt.perception.reset
    filt.perception.reset = lambda: (resets.append(1), reset())
    filt.filter(u_nom, wall_scan(1.0), np.zeros(3), 0.0)
    u, diag = filt.filter(u_nom, wall_scan(1.0), np.array([0.3, 0.0, 0.0]), DT)
    assert diag.status == "odometry-jump-brake" and np.all(u == 0) and diag.n_tracks == 0
    assert resets == [1]
    _, diag = filt.filter(u_nom, wall_scan(0.7), np.array([0.3, 0.0, 0.0]), 2 * DT)
    assert diag.status == "ok" and diag.n_tracks >= 1  # rebuilt from the next scan
    filt.reset()
    _, diag = filt.filter(u_nom, wall_scan(1.0), np.array([0.3, 0.0, 0.0]), 0.0)
    assert diag.status == "ok"  # reset() forgets the last pose


def test_max_pose_jump_and_scan_age_are_validated() -> None:
    for bad in ((0.0, 0.1), (0.1,), (np.nan, 0.1)):
        with pytest.raises(ValueError, match="max_pose_jump"):
            FilterConfig(max_pose_jump=bad)
    with pytest.raises(ValueError, match="max_scan_age"):
        FilterConfig(max_scan_age=0.0)
    with pytest.raises(ValueError, match="backup_retry_max"):
        FilterConfig(backup_retry_time=2.0, backup_retry_max=1.0)
