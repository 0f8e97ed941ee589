"""The zone-activated safety filter (Algorithm 2 of the paper), framework-free.

``SafetyFilter.filter(u_nom, scan, pose, time)`` runs the local perception on the scan,
builds one barrier per tracked ellipse on the look-ahead point, activates the buffer zones
that hold the robot, and returns ``u* = (1 - rho_bar) u_s + rho_bar u_nom``: ``u_s`` from the
CBF-QP, or from the backup MPC when the robot is stuck. What the method does with the
barriers (zones or every track, QP or backup MPC, the blend) is declared by a registered
:class:`~zcbf_gym.control.methods.FilterMethod` (``method=`` takes its name or the object);
:mod:`methods` documents the built-ins (``"cbf-zone"``, the paper's full method;
``"mpc-zone"``, ``"cbf-all"``, ``"mpc-all"``, ``"none"``).

Failure handling inside an episode (never raises, the status says what happened):

- QP infeasible or inaccurate: the max-min-margin LP of :mod:`safety_qp`, else braking.
- Backup MPC failed (or raised): the CBF-QP answer for the same constraints
  (``"backup-failed-fallback"``); the QP's own fallbacks apply beneath it and the status
  then names both (``"backup-failed+qp-infeasible-fallback"``).
- Non-finite barrier data (a broken track): braking, ``u = 0`` (``"invalid-track-data-brake"``).
- Stale scan (none, repeated, all ``NaN``, or late; :mod:`sensor_faults`): "hold", filtering
  against the last tracks predicted forward at their velocity (``"stale-scan-hold"``, or the
  fallback that acted), until the newest fresh scan is older than ``max_scan_age``: then
  braking, ``u = 0`` (``"stale-scan-brake"``); ``FilterDiagnostics.scan_age`` tells its age.
- Odometry jump beyond ``max_pose_jump``: braking for that step and forgetting the tracks
  (they sit in the old odometry frame; the next scan builds them again),
  ``"odometry-jump-brake"``.
- Anything else unexpected: braking (``"internal-error-brake"``), logged with the traceback.

Bounded work: at most ``max_active`` QP rows and ``mpc_max_obstacles`` backup slots (the
most critical tracks), OSQP's ``qp_max_iter``, the backup solver's ``max_iterations``;
``FilterDiagnostics.caps`` names the limits that acted. Time is counted from the first call
after ``reset()`` (also for the perception), so ROS stamps (~1.7e9 s) act as simulated
ones. ``reset()`` restores a new filter's state exactly.

Around the control law: the per-step :class:`FilterDiagnostics`, the status names and the
default track predictor live in :mod:`filter_diagnostics` (``FilterDiagnostics`` is
re-exported here); a call's checked inputs, clock and solve bookkeeping in
:mod:`filter_step`; the backup MPC's engagement (detour target, warm-start reset, the guards
that skip a solve) in :mod:`backup_engagement`.
"""

from __future__ import annotations

import logging
import math
import time as _time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.common.robot_spec import RobotSpec
from zcbf_gym.control.backup_engagement import BackupEngagement
from zcbf_gym.control.backup_inputs import BackupProblem
from zcbf_gym.control.barriers import cbf_rows
from zcbf_gym.control.config import FilterConfig
from zcbf_gym.control.filter_diagnostics import (
    STATUS_INTERNAL_ERROR,
    STATUS_INVALID_TRACKS,
    STATUS_ODOMETRY_JUMP,
    STATUS_PERCEPTION_FAILED,
    STATUS_STALE_HOLD,
    STATUS_STALE_SCAN,
    FilterDiagnostics,
    backup_failed_status,
    constant_velocity_predictor,
    step_diagnostics,
)
from zcbf_gym.control.filter_step import StepClock, StepInputs, StepSolves, checked_scan_time
from zcbf_gym.control.methods import (
    BLEND_NOMINAL,
    BLEND_SAFE,
    BLEND_ZONE,
    BUILTIN_FILTER_METHODS,
    SAFE_INPUT_BACKUP,
    SAFE_INPUT_BACKUP_ALWAYS,
    SAFE_INPUT_PASS_THROUGH,
    FilterMethod,
    as_filter_method,
)
from zcbf_gym.control.safety_qp import STATUS_OK, SafetyQP, project_to_input_set
from zcbf_gym.control.sensor_faults import SensorMonitor, tracks_at
from zcbf_gym.control.zones import StuckDetector, activate_zones
from zcbf_gym.perception.transforms import compose
from zcbf_gym.perception.types import PerceptionResult

logger = logging.getLogger(__name__)

#: The built-in methods' names (kept for older callers): :func:`filter_method_names` is
#: the live list, with the methods registered later (plugins).
FILTER_METHODS = BUILTIN_FILTER_METHODS


class SafetyFilter:
    """Safety filter for a unicycle with a planar LiDAR: nominal input in, safe input out.

    Args:
        robot: footprint radius and input set ``U``.
        config: the parameters; ``FilterConfig()`` when ``None``.
        method: a registered method's name (:func:`~zcbf_gym.control.methods.
            filter_method_names`) or a :class:`~zcbf_gym.control.methods.FilterMethod`.
        perception: an object with ``update(scan, pose, time) -> PerceptionResult``,
            ``predict(steps, dt) -> (n, steps, 5)`` and ``reset()``; defaults to
            ``LocalPerception(config.perception)``.
        backup: an object with ``solve(pose, goal, u_reference, obstacles, clearance,
            u_previous) -> MPCSolution`` and ``reset()``; defaults to
            ``SafeMPC(robot, config.mpc, config.mpc_max_obstacles, config.distance_model)``
            for the methods that use it (built once here: it compiles a CasADi solver).
    """

    def __init__(
        self,
        robot: RobotSpec,
        config: FilterConfig | None = None,
        method: str | FilterMethod = "cbf-zone",
        *,
        perception: object | None = None,
        backup: object | None = None,
    ) -> None:
        if not isinstance(robot, RobotSpec):
            raise TypeError(f"robot must be a RobotSpec, got {type(robot).__name__}")
        config = FilterConfig() if config is None else config
        if not isinstance(config, FilterConfig):
            raise TypeError(f"config must be a FilterConfig, got {type(config).__name__}")
        self.filter_method = as_filter_method(method)
        #: The method's name (what the diagnostics report).
        self.method = self.filter_method.name
        self.robot, self.config = robot, config
        self._perception = self._new_perception() if perception is None else perception
        if backup is None and self.filter_method.uses_backup:
            from zcbf_gym.control.mpc import SafeMPC

            backup = SafeMPC(robot, config.mpc, config.mpc_max_obstacles, config.distance_model)
        self._A, self._b = robot.input_set
        self._u_low, self._u_high = robot.u_low, robot.u_high  # properties: a new array each read
        self._qp = SafetyQP(
            self._A,
            self._b,
            config.max_active,
            input_weights=config.input_weights,
            eps_abs=config.qp_eps_abs,
            eps_rel=config.qp_eps_rel,
            max_iter=config.qp_max_iter,
            polish=config.qp_polish,
            feasibility_tolerance=config.feasibility_tolerance,
        )
        self._stuck = StuckDetector(
            config.stuck_distance,
            config.stuck_tolerance,
            config.stuck_skip_time,
            config.backup_hold_time,
        )
        self._backup = BackupEngagement(backup, robot, config, self.filter_method, self._stuck)
        self._clearance = config.lookahead_clearance(robot.radius)
        speed = max(robot.v_max, -robot.v_min)
        self._monitor = SensorMonitor(speed, robot.w_max, config.max_pose_jump)
        self._clock = StepClock()
        self._held: PerceptionResult | None = None
        self._last_u = np.zeros(2)

    def _new_perception(self) -> object:
        # Imported here: the perception pulls in scipy and numba, which an injected one
        # (e.g. the ground-truth baseline's) does not need.
        from zcbf_gym.perception.pipeline import LocalPerception

        return LocalPerception(self.config.perception)

    def _sensor_pose(self, pose: np.ndarray) -> np.ndarray:
        """The LiDAR's world pose: ``pose`` with ``config.sensor_mount`` composed."""
        mount = self.config.sensor_mount
        return pose if mount == (0.0, 0.0, 0.0) else compose(pose, mount)

    @property
    def perception(self) -> Any:
        """The perception in use (``LocalPerception`` unless one was injected)."""
        return self._perception

    def reset(self) -> None:
        """Return to a new filter's state, bit for bit (call at the start of an episode).

        The perception forgets its tracks (and cached Kalman models), OSQP is set up again
        (warm start, adapted step size); warm starts, stuck log, detour side and time
        origin are cleared.
        """
        self._perception.reset()
        self._backup.reset()
        self._qp.reset()
        self._stuck.reset()
        self._monitor.reset()
        self._clock.reset()
        self._held = None
        self._last_u = np.zeros(2)

    def filter(
        self,
        u_nom: np.ndarray,
        scan: LaserScan,
        pose: np.ndarray,
        time: float,
        goal: np.ndarray | None = None,
        *,
        scan_time: float | None = None,
    ) -> tuple[np.ndarray, FilterDiagnostics]:
        """One control step: perceive, then filter ``u_nom``.

        Args:
            u_nom: nominal input ``(v [m/s], w [rad/s])``; projected into U if outside.
            scan: the latest LiDAR sweep, in the sensor frame (the robot frame moved by
                ``config.sensor_mount``), or None when none arrived; a stale one (repeated,
                all ``NaN``) is detected (see the module doc).
            pose: robot pose ``(x [m], y [m], theta [rad])`` in the world frame.
            time: time [s], finite, not earlier than the previous call's (else ``reset()``).
                Any origin (ROS stamps ~1.7e9 s too): the filter and its perception count
                time from the first call after ``reset()``.
            goal: world-frame goal ``(x, y)`` [m] for the goal-seeking backup MPC, or None
                to make the backup track ``u_nom`` (a predictive safety filter).
            scan_time: acquisition time of ``scan`` [s] (its stamp), same clock as
                ``time`` and not later; defaults to ``time``.

        Raises:
            TypeError: ``scan`` is not a LaserScan or None, a vector holds strings,
                booleans, complex numbers or objects, or a time is not a real number.
            ValueError: bad shapes, non-finite values, or time going backwards.
        """
        start = _time.perf_counter()
        scan_time = checked_scan_time(scan, scan_time, time)
        u_nom, pose, time, goal = self._clock.inputs(u_nom, pose, time, goal)
        scan_time = self._clock.since_origin(scan_time)
        check = self._monitor.check(scan, scan_time, pose, time)
        if check.pose_jump:  # the tracks sit in the old odometry frame: forget them
            self._perception.reset()
            self._held = None
            return self._brake(u_nom, None, STATUS_ODOMETRY_JUMP, start)
        predict = self._perception.predict
        if check.fresh:
            try:
                self._held = self._perception.update(scan, self._sensor_pose(pose), scan_time)
            except Exception:
                logger.exception("perception failed inside the control loop; braking")
                self._held = None
                return self._brake(u_nom, None, STATUS_PERCEPTION_FAILED, start)
        tracks = self._held
        if tracks is None or check.scan_age > self.config.max_scan_age:
            return self._brake(u_nom, tracks, STATUS_STALE_SCAN, start, check.scan_age)
        if check.scan_age > 0.0:  # hold: the last tracks, predicted to now
            tracks = tracks_at(tracks, time)
            predict = constant_velocity_predictor(tracks)
        u, diagnostics = self._control(StepInputs(u_nom, tracks, pose, time, goal, predict, start))
        if check.scan_age > 0.0:
            status = STATUS_STALE_HOLD if diagnostics.status == STATUS_OK else diagnostics.status
            diagnostics = replace(diagnostics, status=status, scan_age=check.scan_age)
        return u, diagnostics

    def filter_tracks(
        self,
        u_nom: np.ndarray,
        tracks: PerceptionResult,
        pose: np.ndarray,
        time: float,
        goal: np.ndarray | None = None,
        predict: Callable[[int, float], np.ndarray] | None = None,
    ) -> tuple[np.ndarray, FilterDiagnostics]:
        """Filter ``u_nom`` against given tracks (bypassing the scan perception).

        For callers with their own perception (and for tests). ``predict(steps, dt)`` gives
        the ``(n, steps, 5)`` ellipses k = 1..steps ahead for the backup MPC; by default the
        tracks are extrapolated at constant velocity (static tracks stay put).
        """
        start = _time.perf_counter()
        if not isinstance(tracks, PerceptionResult):
            raise TypeError(f"tracks must be a PerceptionResult, got {type(tracks).__name__}")
        u_nom, pose, time, goal = self._clock.inputs(u_nom, pose, time, goal)
        if predict is None:
            predict = constant_velocity_predictor(tracks)
        return self._control(StepInputs(u_nom, tracks, pose, time, goal, predict, start))

    def _control(self, step: StepInputs) -> tuple[np.ndarray, FilterDiagnostics]:
        try:
            return self._control_unguarded(step)
        except Exception:
            logger.exception("safety filter failed inside the control loop; braking")
            return self._brake(step.u_given, step.tracks, STATUS_INTERNAL_ERROR, step.start)

    def _control_unguarded(self, step: StepInputs) -> tuple[np.ndarray, FilterDiagnostics]:
        u_given, tracks, pose, time, goal, predict, start = step
        cfg = self.config
        # np.minimum/np.maximum: np.clip's values (u_given is finite) without its overhead.
        u_box = np.minimum(np.maximum(u_given, self._u_low), self._u_high)
        u_nom = project_to_input_set(u_box, self._A, self._b)
        n = tracks.num_tracks
        rates = np.zeros((n, 5))
        rates[:, :2] = np.where(tracks.is_dynamic[:, None], tracks.velocities, 0.0)
        rows = cbf_rows(pose, tracks.ellipses, rates, self._clearance, cfg.lookahead,
                        cfg.distance_model, cfg.backend)  # fmt: skip
        # One test for all: a NaN or inf anywhere (a broken track) makes the sum non-finite.
        if not np.isfinite(rows.value.sum() + rows.lg.sum() + rows.eps.sum()):
            return self._brake(u_given, tracks, STATUS_INVALID_TRACKS, start)
        h_q, active, rho_zone = self._activation(rows.value)
        order = np.flatnonzero(active)
        order = order[np.argsort(h_q[order], kind="stable")]
        lg, rhs = rows.lg[order], -(rows.eps[order] + cfg.gamma * h_q[order])
        mode = "exploration" if order.size else "goal-seeking"
        solves = StepSolves(self._qp, u_nom, lg, rhs)
        u_s, use_backup = self._safe_input(solves, u_nom, pose, time, h_q[order])
        target, use_backup = self._backup.engage(use_backup, pose, goal, tracks, time)
        if use_backup:
            problem = BackupProblem(pose, target, u_nom, self._last_u, self._backup.clearance)
            u_b, ok = self._backup.solve(solves, problem, tracks, rows.value, predict, time)
            if ok:  # the QP (if it ran) only served the stuck test: its status is moot
                u_s, mode, solves.status = u_b, "backup", STATUS_OK
            else:
                u_s = solves.qp()  # its status (set by this or the stuck test's call) stays
                solves.status = backup_failed_status(solves.status)
        rho_bar = {BLEND_ZONE: rho_zone, BLEND_SAFE: 0.0, BLEND_NOMINAL: 1.0}[
            self.filter_method.blend
        ]
        u_star = project_to_input_set((1.0 - rho_bar) * u_s + rho_bar * u_nom, self._A, self._b)
        return self._finish(u_star, step_diagnostics(
            self.method, mode, solves.status, tracks, order.size, solves.n_dropped, u_given,
            u_star, rows.value, rho_bar, solves.solve_time, start, active,
            tuple(sorted(solves.caps)),
        ))  # fmt: skip

    def _activation(self, h: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """``(h used in the rows, active mask, zone weight rho_bar)`` of the barrier values:
        the buffer zones' (``h_hat``), or every track on ``h`` itself (``rho_bar = 0``)."""
        if not self.filter_method.zones:
            return h, np.ones(len(h), dtype=bool), 0.0
        cfg = self.config
        zones = activate_zones(h, cfg.buffer_margin, cfg.buffer_width, cfg.blend_profile)
        return zones.h_hat, zones.active, zones.rho_bar

    def _safe_input(
        self, solves: StepSolves, u_nom: np.ndarray, pose: np.ndarray, time: float,
        h_active: np.ndarray,
    ) -> tuple[np.ndarray, bool]:  # fmt: skip
        """``(u_s, whether the backup MPC is to run)`` as the method declares it.

        ``h_active``: the active rows' barrier values (empty: no track is active).
        """
        method = self.filter_method
        if method.safe_input == SAFE_INPUT_PASS_THROUGH:
            return u_nom, False
        if method.safe_input == SAFE_INPUT_BACKUP_ALWAYS:
            return u_nom, True
        if not h_active.size:
            if method.stuck_backup:  # free of the zones: the stuck log still moves on
                self._stuck.update(pose[:2], time, h_active, False)
            return u_nom, False
        if method.safe_input == SAFE_INPUT_BACKUP:
            return u_nom, True
        u_s = solves.qp()
        if not method.stuck_backup:
            return u_s, False
        change = u_s - u_nom  # sqrt(d . d): np.linalg.norm's formula, without its dispatch
        overriding = math.sqrt(float(change @ change)) > self.config.override_tolerance
        return u_s, self._stuck.update(pose[:2], time, h_active, overriding)

    def _brake(
        self,
        u_given: np.ndarray,
        tracks: PerceptionResult | None,
        status: str,
        start: float,
        scan_age: float = 0.0,
    ) -> tuple[np.ndarray, FilterDiagnostics]:
        n = 0 if tracks is None else tracks.num_tracks
        h = np.full(n, np.nan)
        u = np.zeros(2)
        return self._finish(u, step_diagnostics(
            self.method, "exploration", status, tracks, 0, 0, u_given, u, h, 0.0, 0.0, start,
            np.zeros(n, dtype=bool), scan_age=scan_age,
        ))  # fmt: skip

    def _finish(
        self, u_star: np.ndarray, diagnostics: FilterDiagnostics
    ) -> tuple[np.ndarray, FilterDiagnostics]:
        """Remember the applied input (the backup's rate cost) and return the step's answer."""
        self._last_u = u_star.copy()
        return u_star, diagnostics
