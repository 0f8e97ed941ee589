"""The online-learned barrier (NMPC-CBF baseline): fit, gradient, QP and NMPC filtering."""

from __future__ import annotations

import numpy as np
import pytest

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.common.robot_spec import ROBOT_PRESETS, unicycle_step
from zcbf_gym.control.learned_cbf import LearnedBarrier, LearnedCBFConfig, LearnedCBFFilter

N_BEAMS = 360
ROBOT = ROBOT_PRESETS["turtlebot3_burger"]


def wall_scan(distance: float = 1.0, heading: float = 0.0) -> LaserScan:
    """Scan of a wall ``distance`` ahead along world x, by a robot heading ``heading``.

    Beams within +-69 deg of the wall normal see it (the rest get no return).
    """
    angles = -np.pi + np.arange(N_BEAMS) * 2 * np.pi / N_BEAMS
    world = np.mod(angles + heading + np.pi, 2 * np.pi) - np.pi
    ranges = np.where(np.abs(world) < 1.2, distance / np.cos(world), np.inf)
    return LaserScan(-np.pi, 2 * np.pi / N_BEAMS, 0.12, 3.5, ranges)


@pytest.fixture(scope="module")
def trained() -> LearnedBarrier:
    barrier = LearnedBarrier(LearnedCBFConfig())
    for _ in range(40):
        barrier.update(wall_scan(), np.zeros(3))
    return barrier


def test_untrained_barrier_means_free_space() -> None:
    barrier = LearnedBarrier(LearnedCBFConfig(label_cap=0.7))
    np.testing.assert_allclose(barrier.predict(np.array([[0.0, 0.0], [5.0, -3.0]])), 0.7)


def test_learned_barrier_approximates_the_capped_wall_distance(trained: LearnedBarrier) -> None:
    points = np.array([[0.3, 0.0], [0.6, 0.0], [0.8, 0.0], [0.5, 1.0], [-1.0, 0.0]])
    expected = np.minimum(1.0 - points[:, 0], 0.8)
    np.testing.assert_allclose(trained.predict(points), expected, atol=0.06)
    behind = trained.predict(np.array([[1.1, 0.0], [1.1, 0.5]]))
    assert np.all(behind < 0.0)  # the occupied side is unsafe


def test_analytic_value_and_gradient_match_sklearn_and_finite_differences(
    trained: LearnedBarrier,
) -> None:
    step = 1e-6
    for point in np.random.default_rng(1).uniform(-1.0, 1.5, (10, 2)):
        value, gradient = trained.value_and_gradient(point)
        assert value == pytest.approx(float(trained.predict(point[None])[0]), abs=1e-10)
        numeric = [
            (
                trained.predict((point + step * e)[None])[0]
                - trained.predict((point - step * e)[None])[0]
            )
            / (2 * step)
            for e in np.eye(2)
        ]
        np.testing.assert_allclose(gradient, numeric, rtol=1e-5, atol=1e-6)


def test_qp_filter_slows_the_robot_before_the_wall() -> None:
    lcbf = LearnedCBFFilter(ROBOT, LearnedCBFConfig(controller="qp"))
    u_far, far = lcbf.filter(np.array([ROBOT.v_max, 0.0]), wall_scan(3.0), np.zeros(3), 0.0)
    assert not far.intervened and far.mode == "goal-seeking" and far.rho == 1.0
    np.testing.assert_array_equal(u_far, far.u_safe)
    for _ in range(40):
        u, near = lcbf.filter(np.array([ROBOT.v_max, 0.0]), wall_scan(0.3), np.zeros(3), 0.0)
    # h < gamma-scaled: the CBF condition  Lg h u >= -gamma h  caps the forward speed.
    assert near.intervened and near.mode == "exploration" and near.status == "ok"
    assert near.h_min < 0.15 and u[0] < 0.5 * ROBOT.v_max
    assert near.method == "nmpc-cbf" and near.n_tracks == near.n_active == 1


def test_nmpc_approaches_a_goal_behind_a_wall_without_touching_it() -> None:
    lcbf = LearnedCBFFilter(ROBOT, LearnedCBFConfig())
    pose, wall, modes = np.zeros(3), 0.6, []
    for _ in range(60):
        scan = wall_scan(wall - pose[0], pose[2])
        u, step = lcbf.filter(np.zeros(2), scan, pose, 0.0, goal=np.array([2.0, 0.0]))
        modes.append(step.mode)
        pose = unicycle_step(pose, u[0], u[1], 0.1)
    # It drives toward the goal, then stops in front of the wall (the D-CBF keeps h >= 0 on
    # the learned barrier, which is ~0.05 m pessimistic near the surface).
    assert pose[0] > 0.15 and pose[0] + ROBOT.radius < wall
    assert modes.count("backup") >= 50  # the QP fallback is the exception


def test_config_validation_names_the_field() -> None:
    with pytest.raises(ValueError, match="n_features"):
        LearnedCBFConfig(n_features=2)
    with pytest.raises(ValueError, match="memory_size"):
        LearnedCBFConfig(memory_size=10, batch_size=20)
    with pytest.raises(ValueError, match="controller"):
        LearnedCBFConfig(controller="svm")
    with pytest.raises(ValueError, match="dcbf_decay"):
        LearnedCBFConfig(dcbf_decay=0.0)


def test_nmpc_solver_is_built_once_per_structure_and_shared_exactly() -> None:
    from zcbf_gym.control import learned_cbf

    first, second = LearnedCBFFilter(ROBOT), LearnedCBFFilter(ROBOT)
    assert first._mpc._solver is second._mpc._solver
    other_seed = LearnedCBFFilter(ROBOT, LearnedCBFConfig(seed=1))
    assert other_seed._mpc._solver is not first._mpc._solver  # other features, other NLP

    def run(lcbf: LearnedCBFFilter, other: LearnedCBFFilter | None = None) -> list[np.ndarray]:
        pose, inputs = np.zeros(3), []
        for _ in range(8):
            u, _ = lcbf.filter(np.zeros(2), wall_scan(0.8 - pose[0], pose[2]), pose, 0.0,
                               goal=np.array([2.0, 0.0]))  # fmt: skip
            if other is not None:  # another problem on the same solver in between
                other.filter(np.zeros(2), wall_scan(0.5), np.array([0.1, 0.2, 0.3]), 0.0,
                             goal=np.array([0.0, 2.0]))  # fmt: skip
            inputs.append(u)
            pose = unicycle_step(pose, u[0], u[1], 0.1)
        return inputs

    shared = run(first, second)
    learned_cbf._NMPC_SOLVERS.clear()
    fresh = LearnedCBFFilter(ROBOT)
    assert fresh._mpc._solver is not first._mpc._solver
    np.testing.assert_array_equal(np.array(run(fresh)), np.array(shared))


def test_a_failed_nmpc_is_reported_as_the_backup_failing_and_the_qp_acts() -> None:
    # One IPOPT iteration cannot converge: every step falls back to the CBF-QP.
    lcbf = LearnedCBFFilter(ROBOT, LearnedCBFConfig(max_iterations=1))
    qp_only = LearnedCBFFilter(ROBOT, LearnedCBFConfig(max_iterations=1, controller="qp"))
    u_nom = np.array([ROBOT.v_max, 0.0])
    for _ in range(5):
        u, step = lcbf.filter(u_nom, wall_scan(0.5), np.zeros(3), 0.0, goal=np.array([2.0, 0]))
        u_qp, _ = qp_only.filter(u_nom, wall_scan(0.5), np.zeros(3), 0.0)
        assert step.status.startswith("nmpc-failed") and step.mode != "backup"
        np.testing.assert_array_equal(u, u_qp)  # the same QP on the same learned barrier


def test_reset_forgets_the_learned_barrier_and_the_plan() -> None:
    lcbf = LearnedCBFFilter(ROBOT)
    for _ in range(5):
        lcbf.filter(np.zeros(2), wall_scan(0.4), np.zeros(3), 0.0, goal=np.array([2.0, 0.0]))
    points = np.array([[0.3, 0.0], [0.0, 0.0]])
    assert np.all(lcbf.barrier.predict(points) < lcbf.config.label_cap - 0.05)
    lcbf.reset()
    np.testing.assert_array_equal(lcbf.barrier.predict(points), lcbf.config.label_cap)
    assert lcbf.barrier.samples_seen == 0 and lcbf._mpc._guess is None


def test_filter_arguments_of_the_wrong_kind_are_refused() -> None:
    with pytest.raises(TypeError, match=r"LearnedCBFFilter\.robot must be a RobotSpec"):
        LearnedCBFFilter("turtlebot3_burger")
    with pytest.raises(TypeError, match=r"LearnedCBFFilter\.config must be a LearnedCBFConfig"):
        LearnedCBFFilter(ROBOT, {"n_features": 8})
