"""The OSQP safety QP against an exact active-set enumeration, and its fallback."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest

from zcbf_gym.common import ROBOT_PRESETS, RobotSpec
from zcbf_gym.control.safety_qp import (
    STATUS_BRAKE,
    STATUS_INFEASIBLE,
    STATUS_OK,
    SafetyQP,
    project_to_input_set,
)

BURGER = ROBOT_PRESETS["turtlebot3_burger"]
TOL = 1e-6


def _enumerate_qp(weights, u_nom, G, g):
    """Exact minimizer of sum w_i (u_i - u_nom_i)^2 s.t. G u <= g, by trying every active set.

    A strictly convex 2-D QP has its minimizer at the unconstrained point, on one constraint
    line (weighted projection), or at the intersection of two lines; the best feasible
    candidate is the answer. Returns None if no candidate is feasible.
    """
    W = np.diag(weights)
    W_inv = np.diag(1.0 / np.asarray(weights))
    candidates = [u_nom]
    for i in range(len(g)):
        a = G[i]
        step = (a @ u_nom - g[i]) / (a @ W_inv @ a)
        candidates.append(u_nom - step * W_inv @ a)
    for i, j in itertools.combinations(range(len(g)), 2):
        M = G[[i, j]]
        if abs(np.linalg.det(M)) > 1e-12:
            candidates.append(np.linalg.solve(M, g[[i, j]]))
    best, best_cost = None, np.inf
    for u in candidates:
        if np.all(G @ u <= g + 1e-10):
            cost = (u - u_nom) @ W @ (u - u_nom)
            if cost < best_cost:
                best, best_cost = u, cost
    return best


def _random_instance(rng, n_rows):
    lg = np.column_stack((rng.uniform(-1, 1, n_rows), rng.uniform(-0.08, 0.08, n_rows)))
    if n_rows and rng.random() < 0.3:
        lg[rng.integers(n_rows), 1] = 0.0  # exact zeros must not break the fixed pattern
    h = rng.uniform(-0.1, 0.3, n_rows)
    eps = rng.uniform(-0.1, 0.1, n_rows) * (rng.random(n_rows) < 0.5)
    rhs = -(eps + 2.0 * h)
    u_nom = rng.uniform(BURGER.u_low, BURGER.u_high)
    return u_nom, lg, rhs


@pytest.mark.parametrize("weights", [(1.0, 1.0), (1.0, 0.01)])
def test_qp_matches_exact_enumeration_and_holds_the_cbf_condition(weights) -> None:
    A, b = BURGER.input_set
    qp = SafetyQP(A, b, max_constraints=6, input_weights=weights)
    rng = np.random.default_rng(7)
    n_feasible = 0
    for _ in range(400):
        n_rows = int(rng.integers(0, 5))
        u_nom, lg, rhs = _random_instance(rng, n_rows)
        result = qp.solve(u_nom, lg, rhs)
        assert np.all(A @ result.u <= b + 1e-12)  # in U, exactly (up to round-off)
        reference = _enumerate_qp(weights, u_nom, np.vstack((A, -lg)), np.concatenate((b, -rhs)))
        if reference is None:
            assert result.status == STATUS_INFEASIBLE
            continue
        n_feasible += 1
        assert result.status == STATUS_OK, result.osqp_status
        np.testing.assert_allclose(result.u, reference, atol=TOL)
        if n_rows:
            assert np.min(lg @ result.u - rhs) >= -TOL
    assert n_feasible > 300


def test_extra_input_half_planes_are_respected() -> None:
    robot = RobotSpec("wheel-limited", 0.1, 0.22, 2.84, extra_matrix=((1.0, 0.05),),
                      extra_bound=(0.2,))  # fmt: skip
    A, b = robot.input_set
    qp = SafetyQP(A, b, max_constraints=3)
    rng = np.random.default_rng(8)
    for _ in range(100):
        u_nom, lg, rhs = _random_instance(rng, 2)
        u_nom = robot.scale_into_input_set(u_nom)
        result = qp.solve(u_nom, lg, rhs)
        assert np.all(A @ result.u <= b + 1e-12)
        reference = _enumerate_qp((1, 1), u_nom, np.vstack((A, -lg)), np.concatenate((b, -rhs)))
        if reference is not None:
            np.testing.assert_allclose(result.u, reference, atol=TOL)


def test_infeasible_qp_falls_back_to_the_max_min_margin_input() -> None:
    A, b = BURGER.input_set
    qp = SafetyQP(A, b, max_constraints=4)
    # Obstacles ahead and behind, both too close: no input satisfies both conditions.
    lg = np.array([[-1.0, 0.01], [1.0, -0.02]])
    rhs = np.array([0.15, 0.12])
    result = qp.solve(np.array([0.2, 0.0]), lg, rhs)
    assert result.status == STATUS_INFEASIBLE
    assert np.all(A @ result.u <= b + 1e-12)
    # Reference: best min-margin over a dense grid of U (U is the box here).
    v, w = np.meshgrid(np.linspace(-0.22, 0.22, 401), np.linspace(-2.84, 2.84, 401))
    grid = np.column_stack((v.ravel(), w.ravel()))
    best = np.max(np.min(grid @ lg.T - rhs, axis=1))
    assert np.min(lg @ result.u - rhs) == pytest.approx(best, abs=1e-3)
    assert np.min(lg @ result.u - rhs) >= best - 1e-9


def test_non_finite_rows_brake_without_raising() -> None:
    A, b = BURGER.input_set
    qp = SafetyQP(A, b, max_constraints=2)
    result = qp.solve(np.array([0.1, 0.0]), np.array([[np.nan, 0.0]]), np.array([0.0]))
    assert result.status == STATUS_BRAKE
    np.testing.assert_array_equal(result.u, [0.0, 0.0])
    # And the solver is still usable afterwards.
    ok = qp.solve(np.array([0.1, 0.0]), np.array([[-1.0, 0.0]]), np.array([-0.05]))
    assert ok.status == STATUS_OK
    np.testing.assert_allclose(ok.u, [0.05, 0.0], atol=TOL)


def test_rows_beyond_capacity_are_dropped_and_counted() -> None:
    A, b = BURGER.input_set
    qp = SafetyQP(A, b, max_constraints=2)
    lg = np.array([[-1.0, 0.0], [-1.0, 0.0], [-1.0, 0.0]])
    rhs = np.array([-0.1, -0.05, 0.0])  # the dropped third row would force v <= 0
    result = qp.solve(np.array([0.2, 0.0]), lg, rhs)
    assert result.n_dropped == 1
    np.testing.assert_allclose(result.u, [0.05, 0.0], atol=TOL)


def test_projection_stays_in_the_input_set() -> None:
    A, b = BURGER.input_set
    rng = np.random.default_rng(9)
    for _ in range(200):
        u = rng.uniform(-1, 1, 2) * np.array([0.5, 5.0])
        projected = project_to_input_set(u, A, b)
        assert np.all(A @ projected <= b + 1e-15)
        if np.all(A @ u <= b):
            np.testing.assert_array_equal(projected, u)


def test_projection_of_a_subnormal_component_warns_nothing() -> None:
    # Found by tests/fuzz: b / load overflowed (a RuntimeWarning) in the rows np.where drops.
    A, b = BURGER.input_set
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        projected = project_to_input_set(np.array([1.0, 5e-324]), A, b)
    assert np.all(A @ projected <= b) and projected[0] == pytest.approx(BURGER.v_max)
