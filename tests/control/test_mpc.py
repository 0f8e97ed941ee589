"""Tests for the CasADi MPCs: model, barrier, goal reaching, D-CBF safety, warm start."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from zcbf_gym.common import ROBOT_PRESETS, RobotSpec, unicycle_step
from zcbf_gym.control.mpc import (
    MPCConfig,
    NominalMPC,
    SafeMPC,
    ellipse_barrier,
    unicycle_transition,
)

ROBOT = ROBOT_PRESETS["turtlebot3_burger"]
CLEARANCE = 0.05 + ROBOT.radius
DT = 0.1


def barrier_reference(pose: np.ndarray, ellipse: np.ndarray, clearance: float, L: float) -> float:
    """NOTES.md section 2 with atan2, written independently of the CasADi expression."""
    z = pose[:2] + L * np.array([np.cos(pose[2]), np.sin(pose[2])])
    xc, yc, a, b, th = ellipse
    theta = np.arctan2(z[1] - yc, z[0] - xc) - th
    radius = a * b / np.sqrt(b**2 * np.cos(theta) ** 2 + a**2 * np.sin(theta) ** 2)
    return float(np.hypot(z[0] - xc, z[1] - yc) - radius - clearance - L)


def static(ellipse: list[float], horizon: int = 20) -> np.ndarray:
    return np.tile(np.asarray(ellipse, dtype=float), (horizon + 1, 1))


def test_barrier_matches_polar_radius_formula() -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        pose = rng.uniform([-2, -2, -np.pi], [2, 2, np.pi])
        a = rng.uniform(0.05, 1.0)
        ellipse = np.array([*rng.uniform(-1, 1, 2), a, rng.uniform(0.02, a), rng.uniform(-2, 2)])
        L, clearance = rng.uniform(0, 0.2), rng.uniform(0, 0.3)
        value = float(ellipse_barrier(ca.DM(pose), ca.DM(ellipse), clearance, L))
        assert value == pytest.approx(barrier_reference(pose, ellipse, clearance, L), abs=1e-9)


def test_barrier_is_zero_on_the_inflated_boundary_and_finite_at_centre() -> None:
    ellipse = np.array([1.0, -0.5, 0.4, 0.15, 0.7])
    for theta in np.linspace(0, 2 * np.pi, 13):
        radius = 0.4 * 0.15 / np.hypot(0.15 * np.cos(theta), 0.4 * np.sin(theta))
        direction = np.array([np.cos(0.7 + theta), np.sin(0.7 + theta)])
        point = ellipse[:2] + (radius + 0.2) * direction
        # The point is on the ellipse boundary pushed out by the clearance 0.2 m.
        q = np.array([[np.cos(0.7), np.sin(0.7)], [-np.sin(0.7), np.cos(0.7)]]) @ (
            point - ellipse[:2] - 0.2 * direction
        )
        assert (q[0] / 0.4) ** 2 + (q[1] / 0.15) ** 2 == pytest.approx(1.0)
        assert float(ellipse_barrier(ca.DM([*point, 0.0]), ca.DM(ellipse), 0.2, 0.0)) == (
            pytest.approx(0.0, abs=1e-9)
        )
    centre = ca.DM([1.0, -0.5, 0.0])
    value = float(ellipse_barrier(centre, ca.DM(ellipse), 0.2, 0.0))
    assert np.isfinite(value) and value < -0.2
    gradient = ca.Function("g", [x := ca.SX.sym("x", 3)], [ca.gradient(
        ellipse_barrier(x, ca.DM(ellipse), 0.2, 0.0), x)])(centre)  # fmt: skip
    assert np.all(np.isfinite(np.asarray(gradient)))


def test_transition_matches_exact_unicycle_step() -> None:
    rng = np.random.default_rng(1)
    x, u = ca.SX.sym("x", 5), ca.SX.sym("u", 2)
    step = ca.Function("f", [x, u], [unicycle_transition(x, u, DT)])
    for w in [0.0, 1e-7, -1e-5, 0.3, -2.84, 2.84]:
        pose = rng.uniform([-1, -1, -3], [1, 1, 3])
        v = rng.uniform(-0.22, 0.22)
        predicted = np.asarray(step([*pose, 0, 0], [v, w])).ravel()
        np.testing.assert_allclose(predicted[:3], unicycle_step(pose, v, w, DT), atol=1e-12)
        np.testing.assert_allclose(predicted[3:], [v, w])


def test_scalar_rollout_matches_unicycle_step() -> None:
    problem = NominalMPC(ROBOT)._problem
    rng = np.random.default_rng(2)
    inputs = np.column_stack((rng.uniform(-0.22, 0.22, 20), rng.uniform(-2.84, 2.84, 20)))
    inputs[3, 1], inputs[7, 1] = 0.0, 1e-11  # the straight-line branch
    pose = np.array([0.3, -0.2, 1.0])
    expected = [pose]
    for v, w in inputs:
        expected.append(unicycle_step(expected[-1], v, w, DT))
    np.testing.assert_allclose(problem._rollout(pose, inputs), expected, atol=1e-12)


def test_goal_far_behind_turns_around_instead_of_reversing() -> None:
    # The reverse cost and the pursuit guess: no metres of driving backwards, even when the
    # warm start is a plan that came to rest facing away (as after reaching a previous goal).
    controller = NominalMPC(ROBOT)
    pose, reversed_distance = np.zeros(3), 0.0
    for goal in (np.array([0.5, 0.0]), np.array([-5.0, 0.3])):
        for _ in range(400):
            solution = controller.solve(pose, goal)
            assert solution.success, solution.status
            reversed_distance += max(-solution.u[0], 0.0) * DT
            pose = unicycle_step(pose, *solution.u, DT)
            if np.hypot(*(pose[:2] - goal)) < 0.05:
                break
        assert np.hypot(*(pose[:2] - goal)) < 0.05
    assert reversed_distance < 0.1


@pytest.mark.parametrize("solver", ["fatrop", "ipopt"])
@pytest.mark.parametrize("goal", [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (-0.6, -0.7), (0.5, -0.5)])
def test_nominal_mpc_reaches_goals_with_inputs_in_u(solver: str, goal: tuple) -> None:
    controller = NominalMPC(ROBOT, MPCConfig(solver=solver))
    A, b = ROBOT.input_set
    pose, goal = np.zeros(3), np.asarray(goal)
    for _ in range(90):  # 9 s; the farthest goal is 1 m away at 0.22 m/s
        solution = controller.solve(pose, goal)
        assert solution.success, solution.status
        assert np.all(A @ solution.u <= b + 1e-12)
        assert np.all(solution.inputs @ A.T <= b + 1e-12)
        pose = unicycle_step(pose, *solution.u, DT)
        if np.hypot(*(pose[:2] - goal)) < 0.05:
            break
    assert np.hypot(*(pose[:2] - goal)) < 0.05


def test_nominal_mpc_respects_extra_input_rows() -> None:
    # |v| / v_max + |w| / w_max <= 1: a wheel-speed style diamond.
    robot = RobotSpec(
        name="diamond", radius=0.1, v_max=0.22, w_max=2.84,
        extra_matrix=((1 / 0.22, 1 / 2.84), (1 / 0.22, -1 / 2.84), (-1 / 0.22, 1 / 2.84),
                      (-1 / 0.22, -1 / 2.84)),
        extra_bound=(1.0, 1.0, 1.0, 1.0),
    )  # fmt: skip
    A, b = robot.input_set
    controller = NominalMPC(robot)
    pose, goal = np.zeros(3), np.array([0.3, 0.6])
    for _ in range(80):
        solution = controller.solve(pose, goal)
        assert solution.success
        assert np.all(solution.inputs @ A.T <= b + 1e-9)
        pose = unicycle_step(pose, *solution.u, DT)
    assert np.hypot(*(pose[:2] - goal)) < 0.05


def run_safe_loop(
    mpc: SafeMPC, goal: np.ndarray, predict, steps: int, pose: np.ndarray | None = None
) -> tuple[np.ndarray, float]:
    """Closed loop; returns the final pose and the smallest true h seen at every step."""
    pose = np.zeros(3) if pose is None else pose
    h_min = np.inf
    for t in range(steps):
        obstacles = predict(t)
        solution = mpc.solve(pose, goal, np.zeros(2), obstacles, CLEARANCE)
        assert solution.success, solution.status
        pose = unicycle_step(pose, *solution.u, DT)
        now = predict(t + 1)[:, 0]
        h_min = min(h_min, *(barrier_reference(pose, e, CLEARANCE, mpc.config.lookahead)
                             for e in now))  # fmt: skip
        if np.hypot(*(pose[:2] - goal)) < 0.05:
            break
    return pose, h_min


def test_safe_mpc_reaches_goal_behind_an_obstacle_keeping_h_nonnegative() -> None:
    mpc = SafeMPC(ROBOT, max_obstacles=3)
    obstacles = static([0.9, 0.03, 0.25, 0.12, 0.4])[None]
    pose, h_min = run_safe_loop(mpc, np.array([1.8, 0.0]), lambda t: obstacles, 150)
    assert h_min >= -1e-6
    assert np.hypot(pose[0] - 1.8, pose[1]) < 0.05


def test_safe_mpc_among_static_ellipses_keeps_h_nonnegative() -> None:
    mpc = SafeMPC(ROBOT, max_obstacles=5)
    obstacles = np.stack([
        static([0.7, 0.25, 0.2, 0.1, 0.0]),
        static([0.8, -0.3, 0.25, 0.08, 1.2]),
        static([1.5, 0.1, 0.15, 0.15, 0.0]),
    ])  # fmt: skip
    _, h_min = run_safe_loop(mpc, np.array([2.2, 0.0]), lambda t: obstacles, 120)
    assert h_min >= -1e-6


def test_safe_mpc_avoids_a_moving_ellipse_with_constant_velocity_predictions() -> None:
    mpc = SafeMPC(ROBOT, max_obstacles=2)
    start, velocity = np.array([0.8, -1.0]), np.array([0.0, 0.15])  # crosses the robot's path

    def predict(t: int) -> np.ndarray:
        times = (t + np.arange(21)) * DT
        centres = start + times[:, None] * velocity
        shape = np.tile([0.2, 0.1, np.pi / 2], (21, 1))
        return np.hstack((centres, shape))[None]

    _, h_min = run_safe_loop(mpc, np.array([1.6, 0.0]), predict, 100)
    assert h_min >= -1e-6


def dcbf_residuals(solution, obstacles: np.ndarray, config: MPCConfig) -> np.ndarray:
    h = np.array([[barrier_reference(s, e, CLEARANCE, config.lookahead)
                   for s, e in zip(solution.states, obstacle, strict=True)]
                  for obstacle in obstacles])  # fmt: skip
    return h[:, 1:] - (1 - config.dcbf_decay) * h[:, :-1]


@pytest.mark.parametrize("solver", ["fatrop", "ipopt"])
def test_dcbf_rows_hold_at_the_solution_and_solvers_agree(solver: str) -> None:
    config = MPCConfig(solver=solver)
    obstacles = np.stack([static([0.6, 0.0, 0.2, 0.1, 0.3]), static([0.5, 0.5, 0.1, 0.1, 0.0])])
    pose, goal = np.array([0.0, 0.05, 0.1]), np.array([1.5, 0.1])
    solution = SafeMPC(ROBOT, config, 4).solve(pose, goal, np.zeros(2), obstacles, CLEARANCE)
    assert solution.success
    residuals = dcbf_residuals(solution, obstacles, config)
    assert residuals.min() >= -1e-6
    assert residuals.min() < 1e-3  # the obstacle is in the way: some row is active
    reference = SafeMPC(ROBOT, MPCConfig(solver="ipopt", tolerance=1e-9), 4)
    expected = reference.solve(pose, goal, np.zeros(2), obstacles, CLEARANCE)
    np.testing.assert_allclose(solution.inputs, expected.inputs, atol=1e-3)


def test_padding_slots_are_inactive() -> None:
    obstacles = static([0.7, 0.05, 0.2, 0.1, 0.3])[None]
    pose, goal = np.zeros(3), np.array([1.6, 0.0])
    padded, single = SafeMPC(ROBOT, max_obstacles=10), SafeMPC(ROBOT, max_obstacles=1)
    for _ in range(5):
        a = padded.solve(pose, goal, np.zeros(2), obstacles, CLEARANCE)
        b = single.solve(pose, goal, np.zeros(2), obstacles, CLEARANCE)
        np.testing.assert_allclose(a.inputs, b.inputs, atol=1e-6)
        pose = unicycle_step(pose, *a.u, DT)


@pytest.mark.parametrize("solver", ["fatrop", "ipopt"])
def test_warm_start_needs_fewer_iterations_than_cold(solver: str) -> None:
    config = MPCConfig(solver=solver)
    obstacles = np.stack([static([0.8, 0.1, 0.25, 0.1, 0.3]), static([1.2, -0.3, 0.2, 0.1, 0.0])])
    warm, cold = SafeMPC(ROBOT, config, 2), SafeMPC(ROBOT, config, 2)
    pose, goal = np.zeros(3), np.array([2.0, 0.0])
    warm_iterations, cold_iterations = 0, 0
    for t in range(25):
        solution = warm.solve(pose, goal, np.zeros(2), obstacles, CLEARANCE)
        cold.reset()
        cold_solution = cold.solve(pose, goal, np.zeros(2), obstacles, CLEARANCE, solution.u * 0)
        if t > 0:  # the first call is cold for both
            warm_iterations += solution.iterations
            cold_iterations += cold_solution.iterations
        pose = unicycle_step(pose, *solution.u, DT)
    assert warm_iterations < 0.8 * cold_iterations


def test_filter_mode_tracks_reference_and_slows_before_an_obstacle() -> None:
    mpc = SafeMPC(ROBOT, max_obstacles=1)
    reference = np.array([0.2, 0.5])
    # With u_previous = u_ref the rate cost is zero too, so the optimum is u_k = u_ref.
    free = mpc.solve(np.zeros(3), None, reference, np.zeros((0, 21, 5)), CLEARANCE, reference)
    assert free.success
    np.testing.assert_allclose(free.inputs, np.tile(reference, (20, 1)), atol=1e-5)
    mpc.reset()
    wall = static([0.45, 0.0, 0.3, 0.3, 0.0])[None]  # 0.03 m of slack ahead of the robot
    blocked = mpc.solve(np.zeros(3), None, np.array([0.22, 0.0]), wall, CLEARANCE)
    assert blocked.success
    assert blocked.u[0] < 0.1
    assert dcbf_residuals(blocked, wall, mpc.config).min() >= -1e-6


def test_infeasible_problem_falls_back_without_raising() -> None:
    mpc = SafeMPC(ROBOT, max_obstacles=1)
    # An ellipse that jumps onto the robot one step ahead: no input can keep h >= 0.
    jump = static([3.0, 3.0, 0.1, 0.1, 0.0])
    jump[1:] = [0.0, 0.0, 0.5, 0.5, 0.0]
    failed = mpc.solve(np.zeros(3), np.array([1.0, 0.0]), np.zeros(2), jump[None], CLEARANCE)
    assert not failed.success and failed.fallback == "brake"
    np.testing.assert_array_equal(failed.u, np.zeros(2))
    assert failed.states.shape == (21, 3) and failed.inputs.shape == (20, 2)
    fine = mpc.solve(np.zeros(3), np.array([1.0, 0.0]), np.zeros(2), np.zeros((0, 21, 5)), 0.1)
    assert fine.success and fine.fallback == "none"
    failed = mpc.solve(np.zeros(3), np.array([1.0, 0.0]), np.zeros(2), jump[None], CLEARANCE)
    assert not failed.success and failed.fallback == "shifted_plan"
    np.testing.assert_allclose(failed.inputs[:-1], fine.inputs[1:])


def test_bad_inputs_raise_value_errors() -> None:
    mpc = SafeMPC(ROBOT, max_obstacles=1)
    zeros = np.zeros(2)
    with pytest.raises(ValueError, match="obstacles"):
        mpc.solve(np.zeros(3), None, zeros, np.zeros((1, 5, 5)), 0.1)
    with pytest.raises(ValueError, match="max_obstacles"):
        mpc.solve(np.zeros(3), None, zeros, np.ones((2, 21, 5)), 0.1)
    with pytest.raises(ValueError, match="semi-axes"):
        mpc.solve(np.zeros(3), None, zeros, np.zeros((1, 21, 5)), 0.1)
    with pytest.raises(ValueError, match="pose"):
        mpc.solve(np.array([0.0, np.nan, 0.0]), None, zeros, np.zeros((0, 21, 5)), 0.1)
    with pytest.raises(ValueError, match="clearance"):
        mpc.solve(np.zeros(3), None, zeros, np.zeros((0, 21, 5)), -1.0)
    with pytest.raises(ValueError, match="dcbf_decay"):
        MPCConfig(dcbf_decay=0.0)
    with pytest.raises(ValueError, match="solver"):
        MPCConfig(solver="snopt")
    with pytest.raises(ValueError, match="horizon"):
        MPCConfig(horizon=0)


def test_barrier_agrees_with_the_zone_filter_barrier() -> None:
    """SafeMPC and the CBF-QP must guard the same set: compare with control.barriers."""
    from zcbf_gym.control.barriers import lookahead_point, radial_barrier

    rng = np.random.default_rng(5)
    for _ in range(100):
        pose = rng.uniform([-2, -2, -np.pi], [2, 2, np.pi])
        a = rng.uniform(0.05, 1.0)
        ellipse = np.array([*rng.uniform(-1, 1, 2), a, rng.uniform(0.02, a), rng.uniform(-2, 2)])
        L, clearance = 0.05, 0.3
        z, _ = lookahead_point(pose, L)
        expected = radial_barrier(z, ellipse[None], clearance + L).value[0]
        value = float(ellipse_barrier(ca.DM(pose), ca.DM(ellipse), clearance, L))
        assert value == pytest.approx(expected, abs=1e-9)


def test_equal_structures_share_the_nlp_graph_but_not_the_stateful_solver() -> None:
    from zcbf_gym.control import mpc_problem

    hits = mpc_problem._nlp_graph.cache_info().hits
    first, second = SafeMPC(ROBOT, max_obstacles=2), SafeMPC(ROBOT, max_obstacles=2)
    assert mpc_problem._nlp_graph.cache_info().hits >= hits + 1
    assert first._problem._solver is not second._problem._solver
    obstacles = np.stack([static([0.8, 0.1, 0.25, 0.1, 0.3]), static([1.2, -0.3, 0.2, 0.1, 0.0])])
    pose, goal = np.zeros(3), np.array([2.0, 0.0])
    interleaved = []
    for _ in range(5):  # `second` solves another problem between `first`'s solves
        interleaved.append(first.solve(pose, goal, np.zeros(2), obstacles, CLEARANCE).inputs)
        second.solve(pose + 0.1, goal, np.zeros(2), obstacles[:1], CLEARANCE)
        pose = unicycle_step(pose, *interleaved[-1][0], DT)
    mpc_problem._nlp_graph.cache_clear()
    alone = SafeMPC(ROBOT, max_obstacles=2)  # from a freshly built graph, never interleaved
    pose = np.zeros(3)
    for expected in interleaved:
        inputs = alone.solve(pose, goal, np.zeros(2), obstacles, CLEARANCE).inputs
        np.testing.assert_array_equal(inputs, expected)
        pose = unicycle_step(pose, *inputs[0], DT)


@pytest.mark.parametrize(("model", "atol"), [("radial", 1e-8), ("exact", 1e-10)])
def test_dcbf_rows_are_the_configured_barriers_numpy_values(model: str, atol: float) -> None:
    """The NLP's D-CBF rows come from the barrier's CasADi form; they equal its numpy form's
    (the radial CasADi form's 1e-12 m^2 root guards cost ~1e-10 m)."""
    from support.dcbf_rows import nlp_dcbf_rows, numpy_dcbf_rows

    mpc = SafeMPC(ROBOT, max_obstacles=3, barrier=model)
    assert mpc.barrier.name == model
    obstacles = np.stack([static([0.6, 0.05, 0.3, 0.08, 0.6]), static([0.9, -0.4, 0.1, 0.2, 0.0])])
    pose, goal = np.array([0.0, 0.0, 0.1]), np.array([1.5, 0.1])
    solution = mpc.solve(pose, goal, np.zeros(2), obstacles, CLEARANCE)
    assert solution.success
    rows = nlp_dcbf_rows(mpc, solution, obstacles, CLEARANCE)
    expected = numpy_dcbf_rows(mpc, solution, obstacles, CLEARANCE)
    np.testing.assert_allclose(rows, expected, rtol=0.0, atol=atol)
    assert rows.min() >= -1e-6  # the solution keeps them


def test_exact_backup_is_not_the_radial_one() -> None:
    """For an elongated ellipse seen obliquely the radial barrier over-estimates the
    clearance, so the exact backup's rows (and its plan) differ."""
    from support.dcbf_rows import numpy_dcbf_rows

    obstacles = static([0.6, 0.05, 0.3, 0.08, 0.6])[None]
    pose, goal = np.array([0.0, 0.0, 0.1]), np.array([1.5, 0.1])
    plans = {}
    for model in ("radial", "exact"):
        mpc = SafeMPC(ROBOT, max_obstacles=1, barrier=model)
        plans[model] = mpc.solve(pose, goal, np.zeros(2), obstacles, CLEARANCE)
    exact_mpc = SafeMPC(ROBOT, max_obstacles=1, barrier="exact")
    assert numpy_dcbf_rows(exact_mpc, plans["exact"], obstacles, CLEARANCE).min() >= -1e-6
    assert numpy_dcbf_rows(exact_mpc, plans["radial"], obstacles, CLEARANCE).min() < -1e-4
