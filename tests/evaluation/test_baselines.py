"""Baseline adapters: ground-truth ellipses (MPC-Base) and every method runs in the env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import zcbf_gym
from zcbf_gym.control.barriers import radial_barrier
from zcbf_gym.evaluation.baselines.ground_truth import (
    GroundTruthPerception,
    box_ellipse,
    polygon_ellipse,
    wall_ellipses,
)
from zcbf_gym.evaluation.methods import METHODS
from zcbf_gym.evaluation.runner import Job, run_job

gym.register_envs(zcbf_gym)


def quadratic_form(ellipse: np.ndarray, points: np.ndarray) -> np.ndarray:
    c, s = np.cos(ellipse[4]), np.sin(ellipse[4])
    d = points - ellipse[:2]
    u, v = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
    return (u / ellipse[2]) ** 2 + (v / ellipse[3]) ** 2


def test_box_ellipse_passes_through_the_corners_with_minimal_area() -> None:
    width, height = 0.6, 0.3
    a, b = box_ellipse(width, height)
    corners = np.array([[sx * width / 2, sy * height / 2] for sx in (-1, 1) for sy in (-1, 1)])
    np.testing.assert_allclose(quadratic_form(np.array([0, 0, a, b, 0]), corners), 1.0)
    # Any other aligned ellipse through the corners, a' = t a, has a larger area.
    for t in (0.8, 0.95, 1.05, 1.3):
        a2 = t * a
        b2 = (height / 2) / np.sqrt(1 - (width / 2 / a2) ** 2) if a2 > width / 2 else np.inf
        assert a2 * b2 > a * b


def test_polygon_ellipse_encloses_and_is_near_minimal() -> None:
    angles = np.linspace(0, 2 * np.pi, 6, endpoint=False) + 0.2
    hexagon = np.column_stack((0.3 * np.cos(angles) + 1.0, 0.3 * np.sin(angles) - 2.0))
    ellipse = polygon_ellipse(hexagon)
    assert np.all(quadratic_form(ellipse, hexagon) <= 1.0 + 1e-9)
    # A regular hexagon's minimum enclosing ellipse is its circumcircle.
    np.testing.assert_allclose(ellipse[:2], [1.0, -2.0], atol=5e-3)
    np.testing.assert_allclose(ellipse[2:4], 0.3, rtol=2e-2)


def test_wall_ellipses_measure_the_distance_to_each_wall() -> None:
    bounds = (-2.0, -3.0, 8.0, 3.0)
    walls = wall_ellipses(bounds)
    rng = np.random.default_rng(0)
    for point in rng.uniform((-1.9, -2.9), (7.9, 2.9), (50, 2)):
        h = radial_barrier(point, walls, 0.0).value
        exact = np.array([point[1] + 3.0, 3.0 - point[1], point[0] + 2.0, 8.0 - point[0]])
        np.testing.assert_allclose(h, exact, rtol=1e-3, atol=1e-3)


def test_ground_truth_perception_reports_the_true_obstacles() -> None:
    env = gym.make("zcbf_gym/Navigation-v0", scenario="paper-dynamic")
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.array([0.5, 0.0], dtype=np.float32))
    perception = GroundTruthPerception(env)
    result = perception.update(None, None, 0.5)
    truth = env.unwrapped.ground_truth()
    n = len(truth["obstacle_positions"])
    assert result.num_tracks == n + 4
    np.testing.assert_allclose(result.centers[:n], truth["obstacle_positions"], atol=1e-12)
    np.testing.assert_array_equal(result.is_dynamic[:n], truth["obstacle_is_moving"])
    assert not result.is_dynamic[n:].any() and np.all(
        result.semi_axes[:, 0] >= result.semi_axes[:, 1]
    )
    for ellipse, outline in zip(result.ellipses[:n], truth["obstacle_outlines"], strict=True):
        points = outline[None, :2] if outline.ndim == 1 else outline
        radius = outline[2] if outline.ndim == 1 else 0.0
        if radius:
            np.testing.assert_allclose(ellipse[2:4], radius)
        else:
            assert np.all(quadratic_form(ellipse, points) <= 1.0 + 1e-9)
    predicted = perception.predict(3, 0.2)
    expected = result.centers + 3 * 0.2 * result.velocities
    np.testing.assert_allclose(predicted[:, 2, :2], expected, atol=1e-12)
    env.close()


@pytest.mark.parametrize("method", list(METHODS))
def test_every_method_runs_an_episode_in_the_env(method: str) -> None:
    payload = run_job(Job(method, "paper-static-5", 0, 4).to_dict())
    summary, steps = payload["summary"], payload["steps"]
    assert summary["steps"] == 4 and summary["collisions"] == 0
    assert np.all(np.isfinite(steps["controller_time"])) and steps["controller_time"][-1] > 0
    assert set(steps["status"]) <= {"ok"}
    if method in ("mpc-base", "mpc-all"):
        assert set(steps["mode"]) == {"backup"}  # the D-CBF MPC acts at every step
    assert np.all(np.abs(steps["v"]) <= payload["robot"]["v_max"] + 1e-12)
