"""What the safety filter reports per step: :class:`FilterDiagnostics`, status names, helpers.

The statuses (:data:`FILTER_STATUSES`, documented at :class:`FilterDiagnostics`) name the
fallback that acted; the caps (:data:`FILTER_CAPS`) name the limits that bounded a step's
work. :func:`constant_velocity_predictor` is the default track prediction of
:meth:`SafetyFilter.filter_tracks`.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from zcbf_gym.control.safety_qp import QP_STATUSES, STATUS_OK
from zcbf_gym.perception.types import PerceptionResult

STATUS_PERCEPTION_FAILED = "perception-failed-brake"
STATUS_INVALID_TRACKS = "invalid-track-data-brake"
STATUS_INTERNAL_ERROR = "internal-error-brake"
STATUS_BACKUP_FAILED = "backup-failed-fallback"
#: The NMPC-CBF baseline's own NMPC (its main controller, not a backup) failed.
STATUS_NMPC_FAILED = "nmpc-failed-fallback"
STATUS_STALE_HOLD = "stale-scan-hold"
STATUS_STALE_SCAN = "stale-scan-brake"
STATUS_ODOMETRY_JUMP = "odometry-jump-brake"
_QP_FALLBACKS = tuple(status for status in QP_STATUSES if status != STATUS_OK)
#: Every status a step can report (see :class:`FilterDiagnostics`).
FILTER_STATUSES = (
    STATUS_OK,
    *_QP_FALLBACKS,
    STATUS_BACKUP_FAILED,
    *(f"backup-failed+{status}" for status in _QP_FALLBACKS),
    STATUS_NMPC_FAILED,
    *(f"nmpc-failed+{status}" for status in _QP_FALLBACKS),
    STATUS_PERCEPTION_FAILED,
    STATUS_INVALID_TRACKS,
    STATUS_INTERNAL_ERROR,
    STATUS_STALE_HOLD,
    STATUS_STALE_SCAN,
    STATUS_ODOMETRY_JUMP,
)
CAP_MAX_ACTIVE = "qp-max-active"
CAP_QP_ITERATIONS = "qp-max-iter"
CAP_BACKUP_OBSTACLES = "mpc-max-obstacles"
CAP_BACKUP_ITERATIONS = "mpc-max-iter"
CAP_BACKUP_BACKOFF = "mpc-backoff"
CAP_BACKUP_UNSAFE_START = "mpc-unsafe-start"
#: The limits that can bound a step's work (see ``FilterDiagnostics.caps``).
FILTER_CAPS = (
    CAP_MAX_ACTIVE,
    CAP_QP_ITERATIONS,
    CAP_BACKUP_OBSTACLES,
    CAP_BACKUP_ITERATIONS,
    CAP_BACKUP_BACKOFF,
    CAP_BACKUP_UNSAFE_START,
)
_INTERVENTION_THRESHOLD = 1e-9


def backup_failed_status(qp_status: str) -> str:
    """The status of a step whose backup MPC failed and whose CBF-QP answered with ``qp_status``.

    Both failures are named: ``"backup-failed+qp-infeasible-fallback"`` tells that the
    max-margin LP, not the QP, gave the input after the backup failed.
    """
    return STATUS_BACKUP_FAILED if qp_status == STATUS_OK else f"backup-failed+{qp_status}"


def nmpc_failed_status(qp_status: str) -> str:
    """The same for the NMPC-CBF baseline, whose NMPC failed: ``"nmpc-failed-fallback"``, or
    ``"nmpc-failed+<qp status>"`` when the QP's fallback acted too."""
    return STATUS_NMPC_FAILED if qp_status == STATUS_OK else f"nmpc-failed+{qp_status}"


@dataclass(frozen=True, eq=False)
class FilterDiagnostics:
    """What the filter did at one step (for logging, metrics and rendering).

    Attributes:
        mode: ``"goal-seeking"`` (no zone holds the robot: ``u* = u_nom``),
            ``"exploration"`` (the CBF-QP is in charge) or ``"backup"`` (the MPC is).
        method: the filter variant.
        status: what went wrong and which fallback gave ``u*`` (:data:`FILTER_STATUSES`):

            - ``"ok"``: the controller in charge (QP, backup MPC or pass-through) answered.
            - ``"qp-infeasible-fallback"``: the CBF-QP is infeasible; the max-min-margin LP
              of :mod:`safety_qp` gave the input (violating the worst condition least).
            - ``"qp-failed-fallback"``: OSQP did not solve (e.g. its iteration limit) and
              no exact optimum could be certified; the LP gave the input.
            - ``"qp-fallback-brake"``: the LP failed too (or the rows were not finite):
              ``u = 0``.
            - ``"backup-failed-fallback"``: the backup MPC failed (or raised), or is not
              tried (``"mpc-backoff"`` or ``"mpc-unsafe-start"`` in the caps);
              the CBF-QP answer for the same constraints replaced it.
            - ``"backup-failed+<qp status>"``: the backup failed and the QP that replaced
              it fell back as well, e.g. ``"backup-failed+qp-infeasible-fallback"``.
            - ``"nmpc-failed-fallback"``, ``"nmpc-failed+<qp status>"``: the same for the
              NMPC-CBF baseline (:mod:`learned_cbf`), whose NMPC is its main controller.
            - ``"perception-failed-brake"``, ``"invalid-track-data-brake"`` (a non-finite
              barrier row), ``"internal-error-brake"``: braking, ``u = 0``.
            - ``"stale-scan-hold"``: no fresh scan at this call (none, repeated, all
              ``NaN``) or a late one; the controller in charge answered against the last
              tracks predicted to now (a fallback, if one acted, is named instead).
            - ``"stale-scan-brake"``: the newest fresh scan is older than
              ``FilterConfig.max_scan_age`` (or none came yet): braking, ``u = 0``.
            - ``"odometry-jump-brake"``: the pose jumped beyond ``FilterConfig.max_pose_jump``
              since the last call: braking, ``u = 0``, and the tracks are forgotten.
        caps: the work limits that acted at this step (:data:`FILTER_CAPS`):
            ``"qp-max-active"`` (active rows beyond ``max_active`` left out),
            ``"qp-max-iter"`` (OSQP stopped at ``qp_max_iter``), ``"mpc-max-obstacles"``
            (tracks beyond ``mpc_max_obstacles`` left out of the backup MPC),
            ``"mpc-max-iter"`` (the backup solver stopped at its ``max_iterations``),
            ``"mpc-backoff"`` (the backup was due but skipped: it failed recently, see
            ``FilterConfig.backup_retry_time``), ``"mpc-unsafe-start"`` (the backup was due
            but not tried: a track already violates its clearance, ``h < 0``, where the
            backup's D-CBF rows demand an instant recovery and its solves failed at the
            iteration limit; the CBF-QP, whose rows push the robot back out, answers).
        n_tracks: tracked obstacles.
        n_active: obstacles whose constraint was enforced.
        n_dropped: active obstacles left out beyond ``max_active`` / MPC slots.
        intervened: ``||u* - u_nom|| > 1e-9``.
        u_nominal: the nominal input as given ``(v, w)``.
        u_safe: the applied input ``u*``.
        h_min: smallest barrier value [m] (``nan`` without tracks).
        rho: the blend weight ``rho_bar`` (1: nominal only, 0: safety controller only).
        solve_time: QP + MPC + fallback wall time [s].
        total_time: the whole step including perception [s].
        h: barrier per track [m], ``(n_tracks,)``.
        active: enforced tracks, ``(n_tracks,)`` bool.
        perception: the perception output of this step (predicted to now when stale).
        scan_age: age of the newest fresh scan behind the tracks [s] (0 for a scan taken
            at this call's time; ``inf`` before the first).
    """

    mode: str
    method: str
    status: str
    n_tracks: int
    n_active: int
    n_dropped: int
    intervened: bool
    u_nominal: np.ndarray
    u_safe: np.ndarray
    h_min: float
    rho: float
    solve_time: float
    total_time: float
    h: np.ndarray
    active: np.ndarray
    perception: PerceptionResult | None
    caps: tuple[str, ...] = ()
    scan_age: float = 0.0


def step_diagnostics(
    method: str,
    mode: str,
    status: str,
    tracks: PerceptionResult | None,
    n_active: int,
    n_dropped: int,
    u_given: np.ndarray,
    u_star: np.ndarray,
    h: np.ndarray,
    rho: float,
    solve_time: float,
    start: float,
    active: np.ndarray,
    caps: tuple[str, ...] = (),
    scan_age: float = 0.0,
) -> FilterDiagnostics:
    """The diagnostics of one step (arrays copied; ``total_time`` measured from ``start``)."""
    change = u_star - u_given
    return FilterDiagnostics(
        mode=mode,
        method=method,
        status=status,
        n_tracks=0 if tracks is None else tracks.num_tracks,
        n_active=int(n_active),
        n_dropped=int(n_dropped),
        # sqrt(d . d): np.linalg.norm's own formula for a vector, without its dispatch.
        intervened=math.sqrt(float(change @ change)) > _INTERVENTION_THRESHOLD,
        u_nominal=u_given.copy(),
        u_safe=u_star.copy(),
        h_min=_finite_min(h),
        rho=float(rho),
        solve_time=float(solve_time),
        total_time=_time.perf_counter() - start,
        h=h.copy(),
        active=active.copy(),
        perception=tracks,
        caps=caps,
        scan_age=float(scan_age),
    )


def _finite_min(values: np.ndarray) -> float:
    """The smallest finite entry of ``values`` (``nan`` if none)."""
    if values.size:
        smallest = float(values.min())  # NaN or -inf if an entry is; else finite
        if math.isfinite(smallest):
            return smallest
    finite = values[np.isfinite(values)]
    return float(finite.min()) if finite.size else float("nan")


def constant_velocity_predictor(
    tracks: PerceptionResult,
) -> Callable[[int, float], np.ndarray]:
    """``predict(steps, dt)`` extrapolating dynamic tracks at their estimated velocity."""

    def predict(steps: int, dt: float) -> np.ndarray:
        ellipses = tracks.ellipses
        velocity = np.where(tracks.is_dynamic[:, None], tracks.velocities, 0.0)
        k = dt * np.arange(1, steps + 1)
        out = np.repeat(ellipses[:, None, :], steps, axis=1)
        out[:, :, :2] += velocity[:, None, :] * k[None, :, None]
        return out

    return predict
