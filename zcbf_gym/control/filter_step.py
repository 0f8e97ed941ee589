"""The bookkeeping of one :class:`~zcbf_gym.control.filter.SafetyFilter` call.

Apart from the control law (Algorithm 2, :mod:`filter`) so that the law reads as the paper
states it: what every call shares around it lives here.

- :class:`StepClock`: the checked inputs of a call and the filter's own time, counted from
  the first call after ``reset()`` (ROS stamps, ~1.7e9 s, act as simulated ones) and never
  going backwards; :func:`checked_scan_time` the scan's stamp.
- :class:`StepInputs`: one call's checked inputs, handed from the public entry points
  (``filter``, ``filter_tracks``) to the control law.
- :class:`StepSolves`: one step's solver bookkeeping (status, solve time, dropped rows, the
  caps that acted) across the CBF-QP and the backup MPC.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.common.validation import as_vector, check_real
from zcbf_gym.control.filter_diagnostics import CAP_MAX_ACTIVE, CAP_QP_ITERATIONS
from zcbf_gym.control.safety_qp import STATUS_OK, SafetyQP
from zcbf_gym.perception.types import PerceptionResult


class StepInputs(NamedTuple):
    """One call's checked inputs, from the public entry points to the control law.

    Attributes:
        u_given: the nominal input ``(v [m/s], w [rad/s])`` as given (not yet projected).
        tracks: the tracked ellipses to filter against.
        pose: robot pose ``(x [m], y [m], theta [rad])``, world frame.
        time: time since the first call after ``reset()`` [s].
        goal: world-frame goal ``(x, y)`` [m], or None.
        predict: ``predict(steps, dt) -> (n, steps, 5)``, the tracks ahead.
        start: ``time.perf_counter()`` at the call's start [s] (its computation time).
    """

    u_given: np.ndarray
    tracks: PerceptionResult
    pose: np.ndarray
    time: float
    goal: np.ndarray | None
    predict: Callable[[int, float], np.ndarray]
    start: float


def checked_scan_time(scan: object, scan_time: object, time: object) -> float:
    """``scan_time`` (``time`` when None) after checking it and ``scan``'s type.

    Raises:
        TypeError: ``scan`` is not a LaserScan or None, or ``scan_time`` not a real number.
        ValueError: ``scan_time`` is not finite or later than ``time``.
    """
    if scan is not None and not isinstance(scan, LaserScan):
        raise TypeError(f"scan must be a LaserScan or None, got {type(scan).__name__}")
    scan_time = time if scan_time is None else scan_time
    check_real("", "scan_time", scan_time)
    if scan_time > time:
        raise ValueError(f"scan_time must not be later than time ({time}), got {scan_time}")
    return scan_time


class StepClock:
    """The filter's time: its origin is the first call after :meth:`reset`, and it never
    goes backwards (a call earlier than the previous one is an error, not a new episode)."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Forget the time origin and the last call's time (episode start)."""
        self._last_time: float | None = None
        self._origin: float | None = None

    def inputs(
        self, u_nom: object, pose: object, time: object, goal: object
    ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray | None]:
        """``(u_nom, pose, time since the origin [s], goal)`` checked; sets the origin on
        the first call.

        Raises:
            TypeError: a vector holds strings, booleans, complex numbers or objects, or
                ``time`` is not a real number.
            ValueError: bad shapes, non-finite values, or time going backwards.
        """
        u_nom = as_vector(u_nom, 2, "u_nom")
        pose = as_vector(pose, 3, "pose")
        check_real("", "time", time)
        if self._last_time is not None and time < self._last_time:
            raise ValueError(
                f"time must not go backwards ({time} < {self._last_time}); call reset() first"
            )
        self._last_time = float(time)
        if self._origin is None:
            self._origin = float(time)
        goal = None if goal is None else as_vector(goal, 2, "goal")
        return u_nom, pose, self.since_origin(time), goal

    def since_origin(self, time: float) -> float:
        """``time`` [s] on the filter's clock (after :meth:`inputs` set the origin)."""
        assert self._origin is not None
        return float(time) - self._origin


class StepSolves:
    """One step's solver bookkeeping: status, solve time [s], dropped rows, caps that acted.

    The QP runs at most once a step (its rows do not change): a second :meth:`qp` (the
    backup's fallback after the stuck test's) returns the first answer.
    """

    def __init__(self, qp: SafetyQP, u_nom: np.ndarray, lg: np.ndarray, rhs: np.ndarray):
        self._qp, self._u_nom, self._lg, self._rhs = qp, u_nom, lg, rhs
        self.status, self.solve_time, self.n_dropped = STATUS_OK, 0.0, 0
        self.caps: set[str] = set()
        self._answer: np.ndarray | None = None

    def qp(self) -> np.ndarray:
        """The CBF-QP's answer ``u_s`` over the active rows."""
        if self._answer is not None:
            return self._answer
        result = self._qp.solve(self._u_nom, self._lg, self._rhs)
        self.solve_time += result.solve_time
        self.n_dropped = result.n_dropped
        if self.n_dropped:
            self.caps.add(CAP_MAX_ACTIVE)
        if "maximum iterations" in result.osqp_status:
            self.caps.add(CAP_QP_ITERATIONS)
        self.status = result.status
        self._answer = result.u
        return result.u
