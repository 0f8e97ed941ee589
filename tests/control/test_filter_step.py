"""One filter call's bookkeeping: the clock, the scan stamp's checks, the step's solves."""

from __future__ import annotations

import numpy as np
import pytest

from zcbf_gym.common import ROBOT_PRESETS, LaserScan
from zcbf_gym.control.filter_diagnostics import CAP_MAX_ACTIVE
from zcbf_gym.control.filter_step import StepClock, StepSolves, checked_scan_time
from zcbf_gym.control.safety_qp import STATUS_OK, SafetyQP

ROBOT = ROBOT_PRESETS["turtlebot3_burger"]
STAMP = 1.7e9  # a ROS time stamp [s]


def test_the_clock_counts_from_the_first_call_after_reset() -> None:
    clock = StepClock()
    u, pose, time, goal = clock.inputs([0.1, 0.2], (1.0, 2.0, 0.5), STAMP, None)
    assert time == 0.0 and goal is None
    np.testing.assert_array_equal(u, [0.1, 0.2])
    np.testing.assert_array_equal(pose, [1.0, 2.0, 0.5])
    assert clock.inputs(u, pose, STAMP + 0.25, (3.0, 4.0))[2] == 0.25
    assert clock.since_origin(STAMP + 0.125) == 0.125
    clock.reset()
    assert clock.inputs(u, pose, 5.0, None)[2] == 0.0


def test_the_clock_refuses_time_going_backwards_until_reset() -> None:
    clock = StepClock()
    clock.inputs([0.0, 0.0], [0.0, 0.0, 0.0], 2.0, None)
    with pytest.raises(ValueError, match="time must not go backwards"):
        clock.inputs([0.0, 0.0], [0.0, 0.0, 0.0], 1.0, None)
    clock.reset()
    assert clock.inputs([0.0, 0.0], [0.0, 0.0, 0.0], 1.0, None)[2] == 0.0


@pytest.mark.parametrize(
    ("u", "pose", "time", "goal", "error"),
    [
        ([0.0], [0.0, 0.0, 0.0], 0.0, None, ValueError),
        ([0.0, 0.0], [0.0, np.nan, 0.0], 0.0, None, ValueError),
        ([0.0, 0.0], [0.0, 0.0, 0.0], "0", None, TypeError),
        ([0.0, 0.0], [0.0, 0.0, 0.0], 0.0, [1.0, 2.0, 3.0], ValueError),
    ],
)
def test_the_clock_checks_the_inputs(u, pose, time, goal, error) -> None:
    with pytest.raises(error):
        StepClock().inputs(u, pose, time, goal)


def test_the_scan_stamp_defaults_to_the_call_time_and_is_not_later() -> None:
    scan = LaserScan(-np.pi, 2 * np.pi / 8, 0.12, 3.5, np.full(8, np.inf))
    assert checked_scan_time(scan, None, 2.0) == 2.0
    assert checked_scan_time(None, 1.5, 2.0) == 1.5
    with pytest.raises(ValueError, match="scan_time must not be later than time"):
        checked_scan_time(scan, 2.5, 2.0)
    with pytest.raises(TypeError, match="scan must be a LaserScan or None"):
        checked_scan_time(np.zeros(8), None, 2.0)


class CountingQP:
    """A SafetyQP that counts its solves."""

    def __init__(self, qp: SafetyQP) -> None:
        self.qp, self.solves = qp, 0

    def solve(self, *args):
        self.solves += 1
        return self.qp.solve(*args)


def test_the_qp_runs_once_a_step_and_its_dropped_rows_are_a_cap() -> None:
    qp = CountingQP(SafetyQP(*ROBOT.input_set, max_constraints=1))
    u_nom = np.array([ROBOT.v_max, 0.0])
    lg = np.array([[-1.0, 0.0], [-1.0, 0.5]])  # both rows slow the robot down
    rhs = np.array([-0.05, -0.1])
    solves = StepSolves(qp, u_nom, lg, rhs)
    assert solves.status == STATUS_OK and solves.solve_time == 0.0 and not solves.caps
    first = solves.qp()
    spent = solves.solve_time
    assert qp.solves == 1 and solves.n_dropped == 1 and solves.caps == {CAP_MAX_ACTIVE}
    assert solves.qp() is first and solves.solve_time == spent and qp.solves == 1
    assert first[0] < ROBOT.v_max  # the kept row acted
