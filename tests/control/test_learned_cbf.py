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
    far = lcbf.filter(np.array([ROBOT.v_max, 0.0]), wall_scan(3.0), np.zeros(3))
    assert not far.intervened and far.mode == "qp"
    for _ in range(40):
        near = lcbf.filter(np.array([ROBOT.v_max, 0.0]), wall_scan(0.3), np.zeros(3))
    # h < gamma-scaled: the CBF condition  Lg h u >= -gamma h  caps the forward speed.
    assert near.intervened and near.h < 0.15 and near.u_safe[0] < 0.5 * ROBOT.v_max


def test_nmpc_approaches_a_goal_behind_a_wall_without_touching_it() -> None:
    lcbf = LearnedCBFFilter(ROBOT, LearnedCBFConfig())
    pose, wall, modes = np.zeros(3), 0.6, []
    for _ in range(60):
        scan = wall_scan(wall - pose[0], pose[2])
        step = lcbf.filter(np.zeros(2), scan, pose, goal=np.array([2.0, 0.0]))
        modes.append(step.mode)
        pose = unicycle_step(pose, step.u_safe[0], step.u_safe[1], 0.1)
    # It drives toward the goal, then stops in front of the wall (the D-CBF keeps h >= 0 on
    # the learned barrier, which is ~0.05 m pessimistic near the surface).
    assert pose[0] > 0.15 and pose[0] + ROBOT.radius < wall
    assert modes.count("nmpc") >= 50  # the QP fallback is the exception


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
            step = lcbf.filter(np.zeros(2), wall_scan(0.8 - pose[0], pose[2]), pose,
                               goal=np.array([2.0, 0.0]))  # fmt: skip
            if other is not None:  # another problem on the same solver in between
                other.filter(np.zeros(2), wall_scan(0.5), np.array([0.1, 0.2, 0.3]),
                             goal=np.array([0.0, 2.0]))  # fmt: skip
            inputs.append(step.u_safe)
            pose = unicycle_step(pose, step.u_safe[0], step.u_safe[1], 0.1)
        return inputs

    shared = run(first, second)
    learned_cbf._NMPC_SOLVERS.clear()
    fresh = LearnedCBFFilter(ROBOT)
    assert fresh._mpc._solver is not first._mpc._solver
    np.testing.assert_array_equal(np.array(run(fresh)), np.array(shared))
