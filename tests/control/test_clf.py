"""Tests for the CLF-QP: Lyapunov decrease, agreement with scipy, extra rows."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import nnls

from zcbf_gym.common import ROBOT_PRESETS, RobotSpec, unicycle_step
from zcbf_gym.control.clf import CLFConfig, CLFController

ROBOT = ROBOT_PRESETS["turtlebot3_burger"]


def scipy_reference(controller: CLFController, pose, goal, G=None, g=None) -> np.ndarray:
    """The same QP solved with scipy, built from the problem statement only."""
    cfg, robot = controller.config, controller.robot
    L = cfg.lookahead
    z = pose[:2] + L * np.array([np.cos(pose[2]), np.sin(pose[2])])
    V = float((z - goal) @ (z - goal))
    J = np.array([[np.cos(pose[2]), -L * np.sin(pose[2])], [np.sin(pose[2]), L * np.cos(pose[2])]])
    lg_v = 2 * (z - goal) @ J
    # Solve in y = (v / v_max, w / w_max, sqrt(p) delta): the cost is ||y||^2, well scaled.
    scale = np.array([robot.v_max, robot.w_max, 1.0 / np.sqrt(cfg.slack_weight)])
    A, b = robot.input_set
    constraints_A = np.vstack([np.append(lg_v, -1.0), np.hstack((A, np.zeros((len(b), 1))))])
    constraints_b = np.concatenate([[-cfg.decay_rate * V], b])
    if G is not None:
        constraints_A = np.vstack([constraints_A, np.hstack((G, np.zeros((len(g), 1))))])
        constraints_b = np.concatenate([constraints_b, g])
    scaled_A = constraints_A * scale
    # min ||y||^2 s.t. scaled_A y <= b is a least-distance program: Lawson & Hanson's LDP
    # reduction to non-negative least squares (scipy.optimize.nnls) solves it exactly.
    G, h = -scaled_A, -constraints_b
    E = np.vstack((G.T, h[None, :]))
    f = np.zeros(len(E))
    f[-1] = 1.0
    weights, _ = nnls(E, f, maxiter=1000)
    residual = E @ weights - f
    assert abs(residual[-1]) > 1e-12  # zero would mean an infeasible QP
    y = -residual[:-1] / residual[-1]
    return y * scale


def test_matches_scipy_on_random_instances() -> None:
    rng = np.random.default_rng(3)
    controller = CLFController(ROBOT)
    for _ in range(100):
        pose = rng.uniform([-2, -2, -np.pi], [2, 2, np.pi])
        goal = rng.uniform(-2, 2, 2) * rng.choice([0.02, 0.2, 1.0])
        solution = controller.solve(pose, goal)
        assert solution.success
        expected = scipy_reference(controller, pose, goal)
        np.testing.assert_allclose(solution.u, expected[:2], atol=1e-6)
        assert solution.delta == pytest.approx(expected[2], abs=1e-6)


def test_caller_rows_enter_the_qp() -> None:
    rng = np.random.default_rng(4)
    controller = CLFController(ROBOT, CLFConfig(max_extra_rows=3))
    for _ in range(50):
        pose, goal = rng.uniform([-1, -1, -3], [1, 1, 3]), rng.uniform(-1, 1, 2)
        G = rng.normal(size=(2, 2))
        g = np.abs(rng.normal(size=2)) * 0.05  # u = 0 stays feasible
        solution = controller.solve(pose, goal, G, g)
        assert solution.success
        assert np.all(G @ solution.u <= g + 1e-7)
        np.testing.assert_allclose(
            solution.u, scipy_reference(controller, pose, goal, G, g)[:2], atol=1e-6
        )
    # Rows are cleared between calls.
    free = controller.solve(np.zeros(3), np.array([1.0, 0.0]))
    np.testing.assert_allclose(
        free.u, scipy_reference(controller, np.zeros(3), np.array([1.0, 0.0]))[:2], atol=1e-6
    )


@pytest.mark.parametrize("goal", [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.3), (0.4, -0.9)])
def test_lyapunov_value_decreases_along_the_rollout(goal: tuple) -> None:
    controller = CLFController(ROBOT)
    A, b = ROBOT.input_set
    pose, goal = np.zeros(3), np.asarray(goal)
    values = []
    for _ in range(150):
        solution = controller.solve(pose, goal)
        assert solution.success
        assert np.all(A @ solution.u <= b + 1e-12)
        values.append(solution.value)
        pose = unicycle_step(pose, *solution.u, 0.1)
    values = np.array(values)
    assert np.all(np.diff(values) <= 1e-12)
    assert values[-1] < 1e-3  # the look-ahead point is within ~3 cm of the goal


def test_extra_input_half_planes_hold() -> None:
    robot = RobotSpec(name="limited", radius=0.1, v_max=0.22, w_max=2.84,
                      extra_matrix=((1 / 0.22, 1 / 2.84), (1 / 0.22, -1 / 2.84)),
                      extra_bound=(1.0, 1.0))  # fmt: skip
    controller = CLFController(robot)
    A, b = robot.input_set
    solution = controller.solve(np.zeros(3), np.array([3.0, 2.0]))
    assert solution.success and np.all(A @ solution.u <= b + 1e-9)
    np.testing.assert_allclose(
        solution.u, scipy_reference(controller, np.zeros(3), np.array([3.0, 2.0]))[:2], atol=1e-6
    )


def test_bad_arguments_raise() -> None:
    controller = CLFController(ROBOT, CLFConfig(max_extra_rows=1))
    with pytest.raises(ValueError, match="max_extra_rows"):
        controller.solve(np.zeros(3), np.ones(2), np.ones((2, 2)), np.ones(2))
    with pytest.raises(ValueError, match="pose"):
        controller.solve(np.zeros(2), np.ones(2))
    with pytest.raises(ValueError, match="decay_rate"):
        CLFConfig(decay_rate=0.0)
