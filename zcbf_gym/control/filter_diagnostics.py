"""What the safety filter reports per step: :class:`FilterDiagnostics`, status names, helpers.

The statuses name the fallback that acted (see :mod:`zcbf_gym.control.filter`): ``"ok"``, the
QP's own statuses (:mod:`safety_qp`), and the filter's :data:`STATUS_PERCEPTION_FAILED`,
:data:`STATUS_INVALID_TRACKS`, :data:`STATUS_INTERNAL_ERROR` (all three brake, ``u = 0``) and
:data:`STATUS_BACKUP_FAILED` (the CBF-QP answer replaced the failed backup MPC).
:func:`constant_velocity_predictor` is the default track prediction of
:meth:`SafetyFilter.filter_tracks`.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from zcbf_gym.perception.types import PerceptionResult

STATUS_PERCEPTION_FAILED = "perception-failed-brake"
STATUS_INVALID_TRACKS = "invalid-track-data-brake"
STATUS_INTERNAL_ERROR = "internal-error-brake"
STATUS_BACKUP_FAILED = "backup-failed-fallback"
_INTERVENTION_THRESHOLD = 1e-9


@dataclass(frozen=True, eq=False)
class FilterDiagnostics:
    """What the filter did at one step (for logging, metrics and rendering).

    Attributes:
        mode: ``"goal-seeking"`` (no zone holds the robot: ``u* = u_nom``),
            ``"exploration"`` (the CBF-QP is in charge) or ``"backup"`` (the MPC is).
        method: the filter variant.
        status: ``"ok"`` or what went wrong and which fallback acted (module docstring).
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
        perception: the perception output of this step.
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
) -> FilterDiagnostics:
    """The diagnostics of one step (arrays copied; ``total_time`` measured from ``start``)."""
    finite = h[np.isfinite(h)]
    return FilterDiagnostics(
        mode=mode,
        method=method,
        status=status,
        n_tracks=0 if tracks is None else tracks.num_tracks,
        n_active=int(n_active),
        n_dropped=int(n_dropped),
        intervened=bool(np.linalg.norm(u_star - u_given) > _INTERVENTION_THRESHOLD),
        u_nominal=u_given.copy(),
        u_safe=u_star.copy(),
        h_min=float(finite.min()) if finite.size else float("nan"),
        rho=float(rho),
        solve_time=float(solve_time),
        total_time=_time.perf_counter() - start,
        h=h.copy(),
        active=active.copy(),
        perception=tracks,
    )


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
