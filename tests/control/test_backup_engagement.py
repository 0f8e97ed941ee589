"""The backup MPC across steps: warm-start resets, detour release, the guards on a solve."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from zcbf_gym.common import ROBOT_PRESETS
from zcbf_gym.control.backup_engagement import BackupEngagement
from zcbf_gym.control.backup_inputs import BackupProblem
from zcbf_gym.control.config import FilterConfig
from zcbf_gym.control.filter_diagnostics import (
    CAP_BACKUP_BACKOFF,
    CAP_BACKUP_UNSAFE_START,
    constant_velocity_predictor,
)
from zcbf_gym.control.filter_step import StepSolves
from zcbf_gym.control.methods import get_filter_method
from zcbf_gym.control.safety_qp import SafetyQP
from zcbf_gym.control.zones import StuckDetector
from zcbf_gym.perception.types import PerceptionResult

ROBOT = ROBOT_PRESETS["turtlebot3_burger"]
CONFIG = FilterConfig()
POSE = np.array([0.0, 0.0, 0.0])
GOAL = np.array([3.0, 0.0])
U_NOM = np.array([0.2, 0.0])


def tracks_of(ellipses) -> PerceptionResult:
    """Static tracks with the given ``(n, 5)`` ellipses."""
    ellipses = np.asarray(ellipses, dtype=np.float64).reshape(-1, 5)
    n = len(ellipses)
    return PerceptionResult(
        ids=np.arange(n, dtype=np.int64), centers=ellipses[:, :2].copy(),
        semi_axes=ellipses[:, 2:4].copy(), angles=ellipses[:, 4].copy(),
        is_dynamic=np.zeros(n, dtype=bool), velocities=np.zeros((n, 2)),
        accelerations=np.zeros((n, 2)), covariances=np.zeros((n, 9, 9)),
        ages=np.zeros(n, dtype=np.int64), missed=np.zeros(n, dtype=np.int64),
        points=np.zeros((0, 2)), labels=np.zeros(0, dtype=np.int64), time=0.0,
    )  # fmt: skip


class Solution(NamedTuple):
    u: np.ndarray
    success: bool


class CountingBackup:
    """A backup solver that counts its solves and resets; fixed answer and outcome."""

    def __init__(self, success: bool = True) -> None:
        self.success, self.solves, self.resets = success, 0, 0

    def solve(self, pose, goal, u_reference, obstacles, clearance, u_previous):
        self.solves += 1
        return Solution(np.array([0.1, 0.5]), self.success)

    def reset(self) -> None:
        self.resets += 1


def engagement(method: str, backup: CountingBackup, config: FilterConfig = CONFIG):
    stuck = StuckDetector(config.stuck_distance, config.stuck_tolerance,
                          config.stuck_skip_time, config.backup_hold_time)  # fmt: skip
    return BackupEngagement(backup, ROBOT, config, get_filter_method(method), stuck)


def solves() -> StepSolves:
    qp = SafetyQP(*ROBOT.input_set, max_constraints=4)
    return StepSolves(qp, U_NOM, np.zeros((0, 2)), np.zeros(0))


def test_the_solver_forgets_its_warm_start_when_an_engagement_begins_only() -> None:
    backup = CountingBackup()
    backing = engagement("mpc-all", backup)
    tracks = tracks_of(np.zeros((0, 5)))
    resets = []
    for wanted in (True, True, False, True):
        target, engaged = backing.engage(wanted, POSE, GOAL, tracks, 0.0)
        assert target is GOAL and engaged == wanted  # no stuck test: the goal, as wanted
        resets.append(backup.resets)
    assert resets == [1, 1, 1, 2]
    backing.reset()
    assert backup.resets == 3
    assert backing.engage(True, POSE, GOAL, tracks, 0.0)[1] and backup.resets == 4


def test_a_free_way_to_the_goal_releases_the_stuck_backup_after_its_minimum_time() -> None:
    tracks = tracks_of(np.zeros((0, 5)))
    held = engagement("cbf-zone", CountingBackup())
    assert held.engage(True, POSE, GOAL, tracks, 0.0)[1]  # held for backup_min_time first
    released = engagement("cbf-zone", CountingBackup(), FilterConfig(backup_min_time=0.0))
    assert released.engage(True, POSE, GOAL, tracks, 0.0) == (GOAL, False)
    assert released.engage(True, POSE, None, tracks, 0.0) == (None, True)  # no goal: no detour


def test_the_backup_clearance_has_the_buffer_margin_for_the_zone_methods_only() -> None:
    zones = engagement("mpc-zone", CountingBackup()).clearance
    every_track = engagement("mpc-all", CountingBackup()).clearance
    assert zones == CONFIG.backup_clearance(ROBOT.radius, zones=True)
    assert every_track == CONFIG.backup_clearance(ROBOT.radius, zones=False) < zones


def test_a_start_inside_a_clearance_and_the_backoff_after_a_failure_skip_the_solve() -> None:
    backup = CountingBackup(success=False)
    backing = engagement("mpc-all", backup)
    tracks = tracks_of([[1.0, 0.0, 0.2, 0.2, 0.0]])
    problem = BackupProblem(POSE, GOAL, U_NOM, np.zeros(2), backing.clearance)
    predict = constant_velocity_predictor(tracks)
    step = solves()
    u, ok = backing.solve(step, problem, tracks, np.array([-0.01]), predict, 0.0)
    assert not ok and u is U_NOM and step.caps == {CAP_BACKUP_UNSAFE_START}
    assert backup.solves == 0
    h = np.array([0.5])
    assert not backing.solve(solves(), problem, tracks, h, predict, 0.0)[1]  # tried, failed
    assert backup.solves == 1
    step = solves()
    u, ok = backing.solve(step, problem, tracks, h, predict, 0.5 * CONFIG.backup_retry_time)
    assert not ok and u is U_NOM and step.caps == {CAP_BACKUP_BACKOFF}
    assert backup.solves == 1
    backing.solve(solves(), problem, tracks, h, predict, CONFIG.backup_retry_time)
    assert backup.solves == 2


def test_a_successful_solve_answers_inside_the_input_set() -> None:
    backing = engagement("mpc-all", CountingBackup())
    tracks = tracks_of([[1.0, 0.0, 0.2, 0.2, 0.0]])
    problem = BackupProblem(POSE, GOAL, U_NOM, np.zeros(2), backing.clearance)
    step = solves()
    u, ok = backing.solve(
        step, problem, tracks, np.array([0.5]), constant_velocity_predictor(tracks), 0.0
    )
    A, b = ROBOT.input_set
    assert ok and not step.caps and np.all(A @ u <= b + 1e-9)
    np.testing.assert_allclose(u, [0.1, 0.5])
