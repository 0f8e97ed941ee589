"""Parameters of the zone-activated safety filter, in one frozen, validated config."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from zcbf_gym.common.validation import (
    NON_NEGATIVE,
    POSITIVE,
    check_choice,
    check_fields,
    check_instance,
    check_reals,
    check_typed_fields,
)
from zcbf_gym.control.barriers import barrier_names
from zcbf_gym.control.mpc import MPCConfig
from zcbf_gym.control.zones import BLEND_PROFILES
from zcbf_gym.perception.config import BACKENDS, PerceptionConfig

MAX_MOUNT_OFFSET = 2.0
"""Largest distance [m] of the sensor from the robot centre (RobotSpec's largest radius)."""

BACKUP_MPC_TOLERANCE = 1e-4
"""Default solver tolerance of the backup MPC (see ``FilterConfig.mpc``)."""

INT_RANGES: dict[str, tuple[int, int]] = {
    "max_active": (1, 1024),
    "qp_max_iter": (1, 10**7),
    "mpc_max_obstacles": (1, 64),
    "detour_directions": (4, 3600),
}
"""Allowed ``[low, high]`` of FilterConfig's counts. The upper bounds are far beyond use
(defaults 16, 4000, 8, 36) and refuse typos: the QP is allocated with ``max_active`` rows
and the backup MPC compiled with ``mpc_max_obstacles`` slots when the filter is built, and
OSQP's iteration limit is a C int."""

INT_BOUNDS = {name: {"low": low, "high": high} for name, (low, high) in INT_RANGES.items()}
REAL_BOUNDS: dict[str, Mapping[str, Any]] = {
    "buffer_margin": NON_NEGATIVE,
    "buffer_width": POSITIVE,
    "safe_distance": NON_NEGATIVE,
    "lookahead": POSITIVE,
    "gamma": POSITIVE,
    "qp_eps_abs": POSITIVE,
    "qp_eps_rel": POSITIVE,
    "feasibility_tolerance": POSITIVE,
    "stuck_distance": POSITIVE,
    "stuck_tolerance": POSITIVE,
    "stuck_skip_time": NON_NEGATIVE,
    "backup_min_time": NON_NEGATIVE,
    "backup_hold_time": POSITIVE,
    "override_tolerance": POSITIVE,
    "detour_reach": POSITIVE,
    "backup_retry_time": POSITIVE,
    "backup_retry_max": POSITIVE,
    "max_scan_age": POSITIVE,
}
"""Bounds of FilterConfig's real fields (all finite; see
:func:`~zcbf_gym.common.validation.check_typed_fields`)."""
PAIR_BOUNDS = {"max_pose_jump": {"size": 2, **POSITIVE}, "input_weights": {"size": 2, **POSITIVE}}
"""Bounds of FilterConfig's pairs of reals (both entries finite and > 0)."""


@dataclass(frozen=True)
class FilterConfig:
    """All parameters of :class:`~zcbf_gym.control.filter.SafetyFilter`.

    Args:
        perception: parameters of the local perception.
        backend: ``"numba"`` (compiled kernels) or ``"numpy"`` (the reference code) for the
            filter's and the perception's per-step work, or None (the default) to take
            ``perception.backend`` (itself ``"numba"`` by default). Given, it replaces
            ``perception.backend``: one switch for the whole pipeline, so a test or a
            comparison cannot run half of it on each. Either way it also sets
            ``mpc.backend`` (the backup MPC's start-guess rollouts). After construction
            ``backend`` holds the effective value, equal to ``perception.backend`` and
            ``mpc.backend``.
        buffer_margin: ``c_k`` [m] (>= 0): the QP keeps ``h_hat = h - c_k >= 0``, so ``c_k``
            is the slack left for discrete-time and perception errors. The paper's 0.1 m.
        buffer_width: ``d_k`` [m] (> 0): zones reach ``c_k + d_k`` beyond the clearance;
            inside, the blend weight rises from 0 to 1. The paper's 0.2 m.
        blend_profile: ``"smoothstep"`` or ``"linear"`` (see :func:`zones.blend_weight`).
        safe_distance: ``R_safe`` [m] (>= 0), added to the robot radius.
        lookahead: ``L`` [m] (> 0): barriers sit on ``z = p + L (cos th, sin th)`` so both
            ``v`` and ``w`` enter ``Lg h``; the clearance grows by ``L``.
        gamma: gain of the linear class-K function ``alpha(h) = gamma h`` [1/s] (> 0).
            Larger lets the robot approach faster; ``gamma dt`` well below 1 keeps the
            discrete-time behaviour close to the continuous one.
        distance_model: the name of a registered barrier (:func:`barriers.barrier_names`):
            ``"radial"`` (the paper), ``"exact"`` (signed point-to-ellipse) or a plugin's.
            The QP rows, the backup MPC, the detour planner and the overlays all use it.
        max_active: padded CBF rows in the QP (in [1, 1024], :data:`INT_RANGES`); beyond
            it the most critical obstacles (smallest ``h_hat``) are kept.
        input_weights: weights of ``(v, w)`` in the QP objective (> 0), physical units.
        qp_eps_abs: OSQP absolute tolerance (> 0). OSQP's default 1e-3 violated the CBF
            condition by up to 2.4e-3 here; with 1e-6 and polishing it holds to 1e-6.
        qp_eps_rel: OSQP relative tolerance (> 0).
        qp_max_iter: OSQP iteration limit (in [1, 1e7]).
        qp_polish: OSQP solution polishing.
        feasibility_tolerance: largest accepted constraint violation of a QP answer (> 0);
            larger sends the step to the fallback LP.
        stuck_distance: ``d_bf`` [m] (> 0): a return this close to a logged blocked
            position means the robot is stuck (see :class:`zones.StuckDetector`).
        stuck_tolerance: ``|h_hat|`` below this counts as "on the zone boundary" [m] (> 0).
        stuck_skip_time: log entries younger than this are not compared [s] (>= 0).
        backup_min_time: shortest backup period [s] (>= 0) before a free straight way to
            the goal releases it (``cbf-zone`` with a goal, see :mod:`detour`).
        backup_hold_time: longest backup period per trigger [s] (> 0); the backup is also
            released when the robot leaves every zone.
        override_tolerance: ``||u_s - u_nom||`` above this means the safety controller
            overrides the nominal input (for stuck logging) (> 0).
        mpc: parameters of the backup MPC; defaults to ``MPCConfig(lookahead=lookahead,
            tolerance=1e-4)``. The backup's D-CBF rows need far less accuracy than the
            ``buffer_margin`` they sit inside, and 1e-4 instead of 1e-6 took 6 instead of 8
            FATROP iterations (4.9 vs 5.6 ms median at horizon 20 with 5 obstacles,
            ``scripts/benchmark_filter.py``). Its ``max_iterations`` (100) bounds a solve;
            ``FilterDiagnostics.caps`` says ``"mpc-max-iter"`` when it acts. It is not
            lower because cold solves need many: warm solves took at most 34 iterations in
            18 wrapped random episodes (cbf-zone, mpc-zone, mpc-all; 6 m arena, 8 static
            and 3 dynamic obstacles, seeds 0-5), but the first, cold backup solve of
            paper-static-5 (``MPCPolicy`` nominal) took 90, and with a cap of 40 every solve
            failed (a failure drops the warm start, so each next solve was cold again) and
            the robot never reached the goal. ``MPCConfig(jit=True)`` builds the NLP functions
            as C once per machine (:mod:`~zcbf_gym.control.mpc_compile`: the backup MPC
            alone 4.38 -> 2.17 ms, README's Performance table).
        mpc_max_obstacles: ellipse slots of the backup MPC (in [1, 64]); the tracks with the
            smallest barrier values go in (``"mpc-max-obstacles"`` in the caps when some are
            left out). Unused slots still cost: with 5 obstacles a solver with 8 slots took
            1.33x and one with 12 slots 1.70x the time of one with 5 (``SafeMPC``, horizon
            20, interleaved in one run). 8 covers the obstacles a 2 s horizon can reach in
            the paper's scenes.
        backup_retry_time: after a failed backup solve the backup is not tried for this long
            [s] (> 0), doubling per consecutive failure up to ``backup_retry_max`` [s]
            (>= ``backup_retry_time``); the CBF-QP answers meanwhile (status
            ``"backup-failed..."``, ``"mpc-backoff"`` in the caps). A failing solve runs to
            the iteration limit (0.12-0.29 s measured on the ghost tracks of random-point
            scans, where the backup failed at every step of a stuck period), so this bounds
            how often that cost recurs: once per 0.5-4 s instead of every step.
        max_scan_age: a scan older than this [s] (> 0) is not trusted: the filter brakes
            (status ``"stale-scan-brake"``). Younger stale scans (repeated, late, missing)
            are "held": the filter keeps filtering against the last tracks predicted
            forward. 0.5 s: at the default input set the robot brakes from full speed
            well within the 0.1 m buffer margin plus the zone width.
        max_pose_jump: odometry jumps beyond what the input set allows in the elapsed time
            plus this margin, ``(distance [m], angle [rad])`` (both > 0), brake the robot
            (status ``"odometry-jump-brake"``) for that step: the tracks live in the world
            frame of the odometry, so a jumped pose puts them in the wrong place.
        detour_reach: distance [m] (> 0) of the free waypoint the stuck robot's backup MPC
            heads for instead of the goal (``cbf-zone`` with a goal; see :mod:`detour`).
        detour_directions: rays the detour planner tries (in [4, 3600]).
        sensor_mount: the LiDAR's pose ``(x [m], y [m], yaw [rad])`` in the robot frame
            (translation within :data:`MAX_MOUNT_OFFSET` of the centre). ``filter`` takes
            the robot's pose, as odometry gives it, and the scan in the sensor frame, as the
            driver gives it; the perception works at the composed sensor pose, the barriers
            at the robot's. ``(0, 0, 0)``: the scan is in the robot frame.
    """

    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    backend: str | None = None
    buffer_margin: float = 0.1
    buffer_width: float = 0.2
    blend_profile: str = "smoothstep"
    safe_distance: float = 0.05
    lookahead: float = 0.05
    gamma: float = 2.0
    distance_model: str = "radial"
    max_active: int = 16
    input_weights: tuple[float, float] = (1.0, 1.0)
    qp_eps_abs: float = 1e-6
    qp_eps_rel: float = 1e-6
    qp_max_iter: int = 4000
    qp_polish: bool = True
    feasibility_tolerance: float = 1e-6
    stuck_distance: float = 0.1
    stuck_tolerance: float = 0.02
    stuck_skip_time: float = 1.0
    backup_min_time: float = 1.0
    backup_hold_time: float = 10.0
    override_tolerance: float = 1e-3
    mpc: MPCConfig | None = None
    mpc_max_obstacles: int = 8
    backup_retry_time: float = 0.5
    backup_retry_max: float = 4.0
    max_scan_age: float = 0.5
    max_pose_jump: tuple[float, float] = (0.1, 0.2)
    detour_reach: float = 1.0
    detour_directions: int = 36
    sensor_mount: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        check_instance("FilterConfig", "perception", self.perception, PerceptionConfig)
        if self.backend is None:
            object.__setattr__(self, "backend", self.perception.backend)
        elif check_choice("FilterConfig", "backend", self.backend, BACKENDS) != (
            self.perception.backend
        ):
            perception = dataclasses.replace(self.perception, backend=self.backend)
            object.__setattr__(self, "perception", perception)
        check_typed_fields(self, {**REAL_BOUNDS, **INT_BOUNDS})
        check_fields(self, check_reals, PAIR_BOUNDS)
        check_instance("FilterConfig", "mpc", self.mpc, MPCConfig, allow_none=True)
        if self.mpc is None:
            backup = MPCConfig(lookahead=self.lookahead, tolerance=BACKUP_MPC_TOLERANCE)
            object.__setattr__(self, "mpc", backup)
        if self.mpc.backend != self.backend:
            object.__setattr__(self, "mpc", dataclasses.replace(self.mpc, backend=self.backend))
        if self.backup_retry_max < self.backup_retry_time:
            raise ValueError(
                f"FilterConfig.backup_retry_max must be >= backup_retry_time "
                f"({self.backup_retry_time}), got {self.backup_retry_max}"
            )
        check_choice("FilterConfig", "blend_profile", self.blend_profile, BLEND_PROFILES)
        check_choice("FilterConfig", "distance_model", self.distance_model, barrier_names())
        self._validate_mount()

    def body_clearance(self, robot_radius: float) -> float:
        """``r + R_safe`` [m]: the distance from an ellipse the robot's centre must keep.

        The one home of the zone geometry (see also :meth:`lookahead_clearance`,
        :meth:`backup_clearance`, :meth:`zone_edges`): the filter, its backup, the detour
        planner, the overlays and the figures all read it here.
        """
        return robot_radius + self.safe_distance

    def lookahead_clearance(self, robot_radius: float) -> float:
        """``r + R_safe + L`` [m]: the clearance of the barriers, which sit on the look-ahead
        point ``z = p + L (cos th, sin th)`` (``h = 0`` on this contour)."""
        return self.body_clearance(robot_radius) + self.lookahead

    def backup_clearance(self, robot_radius: float, zones: bool) -> float:
        """The backup MPC's clearance [m]: ``r + R_safe``, plus ``buffer_margin`` for the
        zone methods (their QP keeps ``h_hat = h - c_k >= 0``, and so does their backup)."""
        margin = self.buffer_margin if zones else 0.0
        return self.body_clearance(robot_radius) + margin

    def zone_edges(self) -> tuple[float, float]:
        """``(c_k, c_k + d_k)`` [m]: the barrier values ``h`` at the inner edge of the buffer
        zone (the QP's constraint ``h_hat = 0``) and at its outer edge (where it activates)."""
        return self.buffer_margin, self.buffer_margin + self.buffer_width

    def _validate_mount(self) -> None:
        x, y, yaw = check_reals("FilterConfig", "sensor_mount", self.sensor_mount, 3)
        if math.hypot(x, y) > MAX_MOUNT_OFFSET:
            raise ValueError(
                "FilterConfig.sensor_mount must have its translation within "
                f"{MAX_MOUNT_OFFSET} m of the robot centre, got {self.sensor_mount!r}"
            )
        object.__setattr__(self, "sensor_mount", (x, y, yaw))
