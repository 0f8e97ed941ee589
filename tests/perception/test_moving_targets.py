"""Issue #13's targets on a fast robot with every sensor effect on (wheel odometry, scan
skew, range-dependent noise, mixed pixels, dropouts; ``fast_diff_drive`` at up to 1 m/s).

Scenes, nominal policy and scores live in ``scripts/perception_moving_scenes.py`` (loaded
by path), so that ``scripts/perception_report.py --moving N`` prints the figures asserted
here. The targets not met yet are strict xfails: they fail once the perception meets them,
so that the marker goes with the fix.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from zcbf_gym.envs import NavigationEnv

_PATH = Path(__file__).resolve().parents[2] / "scripts" / "perception_moving_scenes.py"
_spec = importlib.util.spec_from_file_location("perception_moving_scenes", _PATH)
moving = importlib.util.module_from_spec(_spec)
sys.modules["perception_moving_scenes"] = moving
_spec.loader.exec_module(moving)

SEEDS = range(4)  # two episodes with each LiDAR preset of MOVING_LIDARS


@pytest.fixture(scope="module")
def figures() -> dict[str, object]:
    """The episodes of SEEDS by default, without deskewing and without the free-space
    evidence (about 30 s together)."""
    return {
        "default": moving.run_moving(SEEDS),
        "no deskew": moving.run_moving(SEEDS, deskew=False),
        "no free space": moving.run_moving(SEEDS, free_space=None),
    }


def test_noise_free_points_are_owned_by_the_outline_they_lie_on() -> None:
    # The scoring's ground truth: with exact odometry and an ideal sensor every scan point,
    # moved into the true frame, lies on the outline that owns it.
    env = NavigationEnv(moving.scene_generator(), robot="fast_diff_drive", odometry="wheel")
    env.reset(seed=3)
    for _ in range(10):
        env.step(np.array([1.0, 0.3]))
    truth = env.ground_truth()
    odometry = env.odometry_pose
    assert not np.allclose(odometry, truth["robot_pose"])  # the drift is there
    rotation, shift = moving.odometry_to_true(odometry, truth["robot_pose"])
    points = env.scan.to_points(odometry) @ rotation.T + shift
    owner = moving.owners(truth["obstacle_outlines"], env.scenario.arena.bounds, points)
    x_min, y_min, x_max, y_max = env.scenario.arena.bounds
    on_walls = np.minimum(
        np.minimum(np.abs(points[:, 0] - x_min), np.abs(points[:, 0] - x_max)),
        np.minimum(np.abs(points[:, 1] - y_min), np.abs(points[:, 1] - y_max)),
    )
    assert (owner == moving.WALLS).any() and (owner >= 0).any()
    assert on_walls[owner == moving.WALLS].max() < 1e-6


@pytest.mark.slow
def test_static_obstacles_stay_static_and_deskewing_helps(figures) -> None:
    default, plain = figures["default"], figures["no deskew"]
    assert default.static_frames >= 500 and default.wall_frames >= 2000
    # Measured (seeds 0-3): static obstacles 65.9 -> 99.8 %, wall chunks 89.1 -> 99.1 %,
    # velocity RMS 0.59 -> 0.39 m/s without -> with deskewing (without it the points of
    # static surfaces move, and the free-space test says so).
    assert default.static_share >= 0.99
    assert default.wall_share >= plain.wall_share + 0.03
    assert default.velocity_rms < plain.velocity_rms


@pytest.mark.slow
def test_walls_are_99_percent_static(figures) -> None:
    assert figures["default"].wall_share >= 0.99


@pytest.mark.slow
def test_free_space_evidence_keeps_walls_static_and_finds_movers_sooner(figures) -> None:
    # Measured (seeds 0-3) without -> with it: wall chunks 97.6 -> 99.1 %, movers dynamic
    # within 1 s 52.9 -> 64.7 % of 17 sightings, static obstacles 99.1 -> 99.8 %.
    default, alone = figures["default"], figures["no free space"]
    assert default.wall_share >= alone.wall_share + 0.01
    assert default.detected_share > alone.detected_share
    assert default.static_share >= alone.static_share


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured 65 % of 17 sightings dynamic within 1 s")
def test_movers_turn_dynamic_within_1s(figures) -> None:
    default = figures["default"]
    assert len(default.latencies) >= 10
    assert default.detected_share >= 0.95


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured a velocity RMS error of 0.39 m/s")
def test_velocity_error_of_dynamic_tracks(figures) -> None:
    default = figures["default"]
    assert len(default.velocity_errors) >= 100
    assert default.velocity_rms <= 0.1
