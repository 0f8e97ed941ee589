"""Windowed registered-velocity evidence (MotionEvidence): mean, significance, votes."""

from __future__ import annotations

import numpy as np
import pytest

from zcbf_gym.perception.config import PerceptionConfig
from zcbf_gym.perception.motion import MotionEvidence


def _information(std_x: float, std_y: float, angle: float = 0.0) -> np.ndarray:
    """``(1, 2, 2)`` information of a velocity with these standard deviations [m/s]."""
    c, s = np.cos(angle), np.sin(angle)
    rotation = np.array([[c, -s], [s, c]])
    return (rotation @ np.diag([std_x**-2, std_y**-2]) @ rotation.T)[None]


def _feed(evidence: MotionEvidence, velocities: list, information: np.ndarray) -> list:
    """One track; returns the moving votes after each scan."""
    votes = []
    rows = np.array([0])
    for velocity in velocities:
        evidence.advance()
        evidence.record(rows, np.array([velocity], dtype=float), information)
        votes.append(int(evidence.vote(rows)[0][0]))
    return votes


def test_mean_is_the_information_weighted_mean_and_chi2_its_norm() -> None:
    config = PerceptionConfig()
    evidence = MotionEvidence(config)
    evidence.append(1)
    rng = np.random.default_rng(0)
    velocities = rng.normal(size=(6, 2))
    infos = [_information(*rng.uniform(0.05, 0.5, 2), rng.uniform(0, 3)) for _ in range(6)]
    for velocity, info in zip(velocities, infos, strict=True):
        evidence.advance()
        evidence.record(np.array([0]), velocity[None], info)
    total = sum(info[0] for info in infos)
    weighted = sum(info[0] @ v for info, v in zip(infos, velocities, strict=True))
    expected = np.linalg.solve(total + 5.0 * np.eye(2), weighted)  # with the prior
    mean, chi2, count = evidence.mean_velocity(np.array([0]))
    np.testing.assert_allclose(mean[0], expected, rtol=1e-9)
    assert chi2[0] == pytest.approx(expected @ weighted, rel=1e-9)
    assert count[0] == 6


def test_window_forgets_old_scans() -> None:
    config = PerceptionConfig(motion_window=3)
    evidence = MotionEvidence(config)
    evidence.append(1)
    info = _information(0.1, 0.1)
    for velocity in ([1.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]):
        evidence.advance()
        evidence.record(np.array([0]), np.array([velocity]), info)
    mean, _, count = evidence.mean_velocity(np.array([0]))
    np.testing.assert_allclose(mean[0], [0.0, 0.0], atol=1e-12)
    assert count[0] == 3


def test_slow_steady_motion_becomes_significant_while_jitter_does_not() -> None:
    # 0.07 m/s measured with 0.03 m/s noise per scan: the mean, shrunk by the 0.03 m/s
    # floor, reaches chi2 = n (0.04 / 0.03)^2 > 12 after ~7 scans, within the 1 s window.
    config = PerceptionConfig()
    rng = np.random.default_rng(1)
    info = _information(0.03, 0.03)
    slow = MotionEvidence(config)
    slow.append(1)
    votes = _feed(slow, [np.array([0.07, 0.0]) + rng.normal(0, 0.03, 2) for _ in range(10)], info)
    assert votes[-1] >= 1 and 5 <= votes.index(1) <= 9
    still = MotionEvidence(config)
    still.append(1)
    jitter = [rng.normal(0, 0.03, 2) for _ in range(200)]
    assert max(_feed(still, jitter, info)) == 0


def test_one_bad_scan_cannot_make_a_static_track_move() -> None:
    config = PerceptionConfig()
    evidence = MotionEvidence(config)
    evidence.append(1)
    info = _information(0.02, 0.02)
    scans = [np.zeros(2)] * 5 + [np.array([0.8, -0.5])] + [np.zeros(2)] * 5
    assert max(_feed(evidence, scans, info)) == 0


def test_significant_motion_below_the_speed_floor_is_still() -> None:
    config = PerceptionConfig(min_dynamic_speed=0.03)
    evidence = MotionEvidence(config)
    evidence.append(1)
    # 2 cm/s measured with 1 mm/s precision: significant, but slower than the floor.
    assert max(_feed(evidence, [np.array([0.02, 0.0])] * 10, _information(1e-3, 1e-3))) == 0
    fast = MotionEvidence(config)
    fast.append(1)
    assert max(_feed(fast, [np.array([0.05, 0.0])] * 10, _information(1e-3, 1e-3))) > 0


def test_no_information_along_a_direction_gives_no_evidence_there() -> None:
    # A wall along x: the registration says nothing about x; a large x "velocity" there
    # must not count.
    config = PerceptionConfig()
    evidence = MotionEvidence(config)
    evidence.append(1)
    info = np.array([[[0.0, 0.0], [0.0, 1.0 / 0.01**2]]])
    assert max(_feed(evidence, [np.array([0.9, 0.0])] * 10, info)) == 0


def test_votes_wait_for_min_scans_and_rows_follow_keep_and_append() -> None:
    config = PerceptionConfig(motion_min_scans=3)
    evidence = MotionEvidence(config)
    evidence.append(2)
    info = _information(1e-3, 1e-3)
    assert _feed(evidence, [np.array([0.5, 0.0])] * 3, info) == [0, 0, 1]
    evidence.keep(np.array([False, True]))
    evidence.append(1)
    assert evidence.moving_votes.tolist() == [0, 0]
    _, _, count = evidence.mean_velocity(np.arange(2))
    assert count.tolist() == [0, 0]
