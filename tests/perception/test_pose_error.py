"""The pose error term of the motion test, the scan-rate settings and what comes with them
(per-track association gates, the slow-scan warning, seen/coasting tracks)."""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.perception import LocalPerception, PerceptionConfig
from zcbf_gym.perception.association import associate
from zcbf_gym.perception.config import RECORDED_POSE_ERROR, SCAN_COUNT_SECONDS
from zcbf_gym.perception.pose_error import robot_rates, with_pose_error

_REPORT = Path(__file__).resolve().parents[2] / "scripts" / "perception_report.py"
if "perception_report" in sys.modules:
    report = sys.modules["perception_report"]
else:
    _spec = importlib.util.spec_from_file_location("perception_report", _REPORT)
    report = importlib.util.module_from_spec(_spec)
    sys.modules["perception_report"] = report
    _spec.loader.exec_module(report)


def _covariance(centers: np.ndarray, sensor: np.ndarray, st: float, sh: float) -> np.ndarray:
    lever = np.column_stack((-(centers[:, 1] - sensor[1]), centers[:, 0] - sensor[0]))
    return st**2 * np.eye(2) + sh**2 * lever[:, :, None] * lever[:, None, :]


def test_full_rank_information_gets_the_pose_covariance_added() -> None:
    rng = np.random.default_rng(0)
    a = rng.normal(size=(20, 2, 2))
    information = a @ a.transpose(0, 2, 1) * 50.0 + np.eye(2)
    centers = rng.uniform(-6.0, 6.0, size=(20, 2))
    sensor = np.array([0.5, -1.0])
    speed, yaw_rate = 0.8, 0.4
    spans = rng.uniform(0.1, 1.0, size=20)
    errors = (0.1, 0.1, 0.02, 0.01, 0.005)
    out = with_pose_error(information, centers, sensor, speed, yaw_rate, spans, errors)
    jitter = _covariance(centers, sensor, 0.01, 0.005) * (2.0 / spans**2)[:, None, None]
    expected = np.linalg.inv(
        np.linalg.inv(information) + _covariance(centers, sensor, 0.08, 0.04 + 0.016) + jitter
    )
    np.testing.assert_allclose(out, expected, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(out[:, 0, 1], out[:, 1, 0])


def test_a_wall_chunks_rank_one_information_keeps_its_normal() -> None:
    normal = np.array([math.cos(0.3), math.sin(0.3)])
    information = 400.0 * np.outer(normal, normal)[None]
    centers, sensor = np.array([[4.0, 1.0]]), np.zeros(2)
    errors = (0.1, 0.1, 0.02, 0.0, 0.0)
    out = with_pose_error(information, centers, sensor, 0.5, 0.2, np.ones(1), errors)
    variance = normal @ _covariance(centers, sensor, 0.05, 0.03)[0] @ normal
    np.testing.assert_allclose(out[0], np.outer(normal, normal) / (1 / 400.0 + variance))


def test_a_standing_robot_without_jitter_or_zero_errors_leave_the_information_alone() -> None:
    information = np.tile(np.eye(2), (3, 1, 1))
    centers = np.ones((3, 2))
    spans = np.ones(3)
    moving = (0.1, 0.1, 0.1, 0.0, 0.0)
    assert with_pose_error(information, centers, np.zeros(2), 0.0, 0.0, spans, moving) is (
        information
    )
    none = (0.0,) * 5
    assert with_pose_error(information, centers, np.zeros(2), 1.0, 1.0, spans, none) is (
        information
    )
    # Jitter alone acts on a standing robot too, less over a longer span.
    jitter = (0.0, 0.0, 0.0, 0.01, 0.005)
    short = with_pose_error(information, centers, np.zeros(2), 0.0, 0.0, 0.1 * spans, jitter)
    long = with_pose_error(information, centers, np.zeros(2), 0.0, 0.0, spans, jitter)
    assert np.all(np.trace(short, axis1=1, axis2=2) < np.trace(long, axis1=1, axis2=2))
    assert np.all(np.trace(long, axis1=1, axis2=2) < 2.0)


def test_robot_rates_wrap_the_heading() -> None:
    speed, yaw_rate = robot_rates(np.array([3.0, 4.0, -3.1]), np.array([0.0, 0.0, 3.1]), 0.5)
    assert speed == pytest.approx(10.0)
    assert yaw_rate == pytest.approx((2 * math.pi - 6.2) / 0.5)
    assert robot_rates(np.zeros(3), None, 0.1) == (0.0, 0.0)


@pytest.mark.parametrize("period", [0.1, 0.25, 2.0])
def test_for_scan_period_keeps_the_durations(period: float) -> None:
    config = PerceptionConfig.for_scan_period(period, motion_chi2=9.0)
    assert config.scan_period == period and config.motion_chi2 == 9.0
    for name, (seconds, lowest) in SCAN_COUNT_SECONDS.items():
        count = getattr(config, name)
        assert count >= lowest
        if count > lowest and name != "motion_min_scans":
            assert abs(count * period - seconds) <= period / 2 + 1e-12
    assert config.motion_min_scans <= config.motion_window
    # 10 Hz is the defaults.
    if period == 0.1:
        assert config == PerceptionConfig(motion_chi2=9.0)
    with pytest.raises(ValueError, match="scan_period"):
        PerceptionConfig.for_scan_period(0.0)
    with pytest.raises(TypeError, match="scan_period"):
        PerceptionConfig.for_scan_period("0.1")  # type: ignore[arg-type]


def test_per_track_gates_are_the_same_in_both_backends() -> None:
    tracks = np.array([[0.0, 0.0], [5.0, 0.0]])
    detections = np.array([[0.8, 0.0], [5.8, 0.0]])
    gates = np.array([1.0, 0.5])  # only the first (a dynamic track) reaches its detection
    for compiled in (False, True):
        rows, cols = associate(tracks, detections, gates, compiled)
        assert rows.tolist() == [0] and cols.tolist() == [0]
        rows, cols = associate(tracks, detections, 1.0, compiled)
        assert rows.tolist() == [0, 1]


def _wall_scan() -> LaserScan:
    angles = np.linspace(-0.5, 0.5, 101)
    return LaserScan(-0.5, 0.01, 0.1, 10.0, 3.0 / np.cos(angles))


def test_slow_scans_warn_once_and_results_say_which_tracks_were_seen() -> None:
    perception = LocalPerception(PerceptionConfig(max_missed=3))
    pose = np.zeros(3)
    blank = LaserScan(-0.5, 0.01, 0.1, 10.0, np.full(101, np.inf))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        seen = perception.update(_wall_scan(), pose, 0.0)
        perception.update(_wall_scan(), pose, 0.1)
        assert not caught
        coasting = perception.update(blank, pose, 1.0)  # 0.9 s: 9 periods
        perception.update(blank, pose, 2.0)
    assert len(caught) == 1 and "for_scan_period" in str(caught[0].message)
    assert seen.seen.all() and not seen.coasting.any() and seen.num_tracks >= 1
    assert coasting.coasting.all() and not coasting.seen.any()


def _at_speed(velocities: np.ndarray, speed: float) -> np.ndarray:
    norm = np.hypot(velocities[:, 0], velocities[:, 1])[:, None]
    return np.where(norm > 0, velocities / np.maximum(norm, 1e-12) * speed, 0.0)


@pytest.mark.parametrize(("seed", "speed"), [(0, 0.5), (1, 1.0)])
def test_walking_obstacles_turn_dynamic_within_1s_next_to_a_fast_robot(
    seed: int, speed: float
) -> None:
    # The recorded-pose settings must not buy static walls with missed people: the robot
    # drives at 1 m/s (the held-out hallway recording's speed), the movers at walking pace.
    # Measured: latencies 0.8/0.7/0.6 s at 0.5 m/s, 0.5/0.6/0.3 s at 1 m/s (seeds 0-2;
    # 0.7/0.5/0.3 and the same without the pose error terms).
    scene = report.make_scene("dynamic", seed)
    scene = dataclasses.replace(
        scene,
        robot_speed=1.0,
        circle_velocities=_at_speed(scene.circle_velocities, speed),
        box_velocities=_at_speed(scene.box_velocities, speed),
    )
    metrics = report.run_scene(scene, PerceptionConfig(**RECORDED_POSE_ERROR), seed=seed)
    assert len(metrics.latencies) >= 1 and max(metrics.latencies) <= 1.0 + 1e-9
    assert metrics.static_share >= 0.98
