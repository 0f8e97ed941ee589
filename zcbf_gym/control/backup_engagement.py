"""The safety filter's backup MPC across steps: when it runs, where it heads, when it is
skipped.

Algorithm 2 of the paper switches to the backup MPC when the robot is stuck; the filter
(:mod:`filter`) decides that from the step's barriers and the method. What it takes to act
on that decision over many steps is here, apart from the control law:

- the target: a detour waypoint (:mod:`detour`) while the stuck test holds the backup,
  released once the way to the goal is free, else the goal;
- the warm start: a plan from an earlier engagement is stale, so the solver is reset when an
  engagement begins;
- the guards that skip a solve (the CBF-QP answers instead): a start inside a clearance
  (``h < 0``), and the back-off after failures (:class:`~zcbf_gym.control.backup_inputs.
  BackupBackoff`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from zcbf_gym.common.robot_spec import RobotSpec
from zcbf_gym.control.backup_inputs import BackupBackoff, BackupProblem, solve_backup
from zcbf_gym.control.config import FilterConfig
from zcbf_gym.control.detour import DetourPlanner, detour_target
from zcbf_gym.control.filter_diagnostics import CAP_BACKUP_BACKOFF, CAP_BACKUP_UNSAFE_START
from zcbf_gym.control.filter_step import StepSolves
from zcbf_gym.control.methods import FilterMethod
from zcbf_gym.control.zones import StuckDetector
from zcbf_gym.perception.types import PerceptionResult


class BackupEngagement:
    """The backup MPC of one filter, engaged and released step by step.

    Args:
        solver: the backup MPC (``solve(...)``, ``reset()``), or None for a method that
            never engages it.
        robot: the filter's robot (footprint radius, input set).
        config: the filter's parameters.
        method: the filter's method (whether the stuck test engages the backup, the margin
            of its clearance).
        stuck: the filter's stuck detector, which a detour releases.
    """

    def __init__(
        self,
        solver: Any,
        robot: RobotSpec,
        config: FilterConfig,
        method: FilterMethod,
        stuck: StuckDetector,
    ) -> None:
        self.solver = solver
        self._robot, self._config, self._method, self._stuck = robot, config, method, stuck
        self._detour = DetourPlanner(config.detour_reach, config.detour_directions,
                                     barrier=config.distance_model)  # fmt: skip
        self._backoff = BackupBackoff(config.backup_retry_time, config.backup_retry_max)
        #: The backup's clearance to every track [m] (with the buffer margin for the zone
        #: methods).
        self.clearance = config.backup_clearance(robot.radius, zones=method.backup_margin)
        self._engaged = False

    def reset(self) -> None:
        """Forget the solver's warm start, the detour side and past failures."""
        if self.solver is not None:
            self.solver.reset()
        self._detour.reset()
        self._backoff.reset()
        self._engaged = False

    def engage(
        self, wanted: bool, pose: np.ndarray, goal: np.ndarray | None,
        tracks: PerceptionResult, time: float,
    ) -> tuple[np.ndarray | None, bool]:  # fmt: skip
        """``(the backup's target, whether it runs this step)`` when the method ``wanted`` it.

        The target is a detour waypoint when the stuck test engaged the backup (released
        once the way to the goal is free), else the goal (None: track the nominal input).
        ``time`` [s] is the filter's.
        """
        target, engaged = self._target(wanted, pose, goal, tracks, time)
        if engaged and not self._engaged:
            self.solver.reset()  # a plan from an earlier engagement is a stale warm start
        self._engaged = engaged
        return target, engaged

    def _target(
        self, engaged: bool, pose: np.ndarray, goal: np.ndarray | None,
        tracks: PerceptionResult, time: float,
    ) -> tuple[np.ndarray | None, bool]:  # fmt: skip
        if not (engaged and self._method.stuck_backup and goal is not None):
            self._detour.reset()
            return goal, engaged
        cfg = self._config
        target = detour_target(self._detour, self._stuck, pose, goal, tracks.ellipses,
                               cfg.body_clearance(self._robot.radius), cfg.buffer_margin,
                               time, cfg.backup_min_time)  # fmt: skip
        return (goal, False) if target is None else (target, True)

    def solve(
        self, solves: StepSolves, problem: BackupProblem, tracks: PerceptionResult,
        h: np.ndarray, predict: Callable[[int, float], np.ndarray], time: float,
    ) -> tuple[np.ndarray, bool]:  # fmt: skip
        """``(u_b, ok)`` of the backup MPC, unless a guard skips it (``ok`` False).

        ``h``: every track's barrier value; ``solves`` gains the solve time and the caps
        that acted.
        """
        # Inside a clearance (h < 0) the D-CBF rows demand an instant recovery: such
        # solves failed at the iteration limit (220 of 220 in the soak scene, each
        # 0.12-0.29 s; the 54 successes all started with h_hat >= 0.058 m).
        if h.min(initial=np.inf) < 0.0:
            solves.caps.add(CAP_BACKUP_UNSAFE_START)
            return problem.u_reference, False
        if not self._backoff.allows(time):
            solves.caps.add(CAP_BACKUP_BACKOFF)
            return problem.u_reference, False
        u_b, ok, backup_time = solve_backup(self.solver, problem, tracks, h, predict,
                                            self._config, self._robot, solves.caps)  # fmt: skip
        solves.solve_time += backup_time
        self._backoff.record(time, ok)
        return u_b, ok
