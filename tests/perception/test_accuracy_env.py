"""Perception accuracy in the simulator, scored against the env's ground truth.

Scenes, path follower and scores live in ``scripts/perception_env_scenes.py`` (loaded by
path) so that ``scripts/perception_report.py --env`` prints the figures asserted here. A
test may use ``zcbf_gym.envs``; the perception package itself never does.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from zcbf_gym.common.robot_spec import TURTLEBOT3_BURGER
from zcbf_gym.envs.geometry import point_clearance
from zcbf_gym.envs.lidar import Lidar, LidarConfig
from zcbf_gym.envs.world import World

_PATH = Path(__file__).resolve().parents[2] / "scripts" / "perception_env_scenes.py"
_spec = importlib.util.spec_from_file_location("perception_env_scenes", _PATH)
scenes = importlib.util.module_from_spec(_spec)
sys.modules["perception_env_scenes"] = scenes
_spec.loader.exec_module(scenes)


def test_outline_distances_match_pymunk_point_clearance() -> None:
    scenario, _ = scenes.SCENES["env-dynamic"]()
    world = World(scenario, TURTLEBOT3_BURGER, np.random.default_rng(0))
    for _ in range(25):  # let the moving obstacles move off their start
        world.step(np.array([0.1, 0.2]))
    scan = Lidar(LidarConfig(), world).scan()
    points = scan.to_points(world.robot_pose)
    distances = scenes.outline_distances(world, points)
    for column, shapes in enumerate([*world.obstacle_shapes, world.wall_shapes]):
        expected = [abs(point_clearance(shapes, p)) for p in points[::7]]
        np.testing.assert_allclose(distances[::7, column], expected, atol=1e-9)
    # Noise-free hits lie on some outline.
    assert distances.min(axis=1).max() < 1e-6


def _check(metrics: scenes.EnvMetrics) -> None:
    assert not metrics.collided  # premise: the scripted path is clear
    assert metrics.static_frames > 500 and metrics.wall_frames > 1000
    # Issue targets, with static obstacles and wall chunks counted separately.
    assert metrics.static_share >= 0.99
    assert metrics.wall_share >= 0.99
    # Every clustered obstacle point is inside its track's ellipse (3 sigma of noise).
    assert metrics.coverage == 1.0 and metrics.max_outside <= 0.03
    assert metrics.noise_share <= 0.02  # points DBSCAN left unclustered


@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.slow)])
def test_static_scene_against_ground_truth(seed: int) -> None:
    metrics = scenes.run_env_scene("env-static", seed)
    _check(metrics)
    assert metrics.moving_seen == 0 and not metrics.velocity_errors


@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.slow)])
def test_dynamic_scene_against_ground_truth(seed: int) -> None:
    metrics = scenes.run_env_scene("env-dynamic", seed)
    _check(metrics)
    assert metrics.moving_seen == 4
    assert max(metrics.latencies) <= 1.0
    assert len(metrics.velocity_errors) > 500
    # Frames within 1 s after a bounce or waypoint turn are scored apart (reversal_rms).
    assert metrics.velocity_rms <= 0.05


def test_slow_movers_of_the_paper_dynamic_layout() -> None:
    # Four obstacles at 0.07-0.1 m/s (half the robot's top speed and below).
    metrics = scenes.run_env_scene("paper-dynamic", 0)
    assert not metrics.collided and metrics.static_frames > 200 and metrics.wall_frames > 500
    assert metrics.static_share >= 0.99 and metrics.wall_share >= 0.99
    assert metrics.static_flips == 0 and metrics.wall_flips == 0
    assert metrics.coverage == 1.0 and metrics.max_outside <= 0.03
    latency = metrics.latency_by_name
    # 0.09 m/s circles (one crossing tangentially to the robot's view, one orbiting):
    # dynamic within 1 s of first sight (stamps on the 0.1 s grid, hence the 1e-9).
    assert latency["crosser-up"] <= 1.0 + 1e-9 and latency["orbiter"] <= 1.0 + 1e-9
    # The 0.3 m box moving along the face it shows the robot is the registration's known
    # blind spot (a flat face sliding along itself): dynamic once a second face shows.
    assert np.isfinite(latency["crosser-down"])
    assert metrics.velocity_rms <= 0.05
