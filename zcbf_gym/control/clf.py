"""CLF-QP goal-seeking controller (the paper's eq. 6), solved with OSQP.

    u* = argmin_{u, delta} ||u / u_max||^2 + p delta^2
         s.t.  Lf V + Lg V u + c3 V <= delta,   A u <= b,   [optional rows G u <= g]

V = ||z - goal||^2 on the look-ahead point z = p + L (cos th, sin th). On the robot centre
the unicycle's turn rate w never enters Lg V (relative degree, docs/method.md section 3), so the QP
could only drive along the current heading; on z, ``dz/dt = J(th) u`` with
``J = [[cos th, -L sin th], [sin th, L cos th]]`` and both inputs act. The unicycle is
driftless, so Lf V = 0. Inputs are normalized by ``(v_max, w_max)`` in the cost (the paper's
``||u||^2`` would weigh 1 rad/s like 1 m/s).

The paper's eq. 6 also carries the CBF row. Here the pure CLF-QP is the nominal controller;
callers that want CBF rows in the same QP pass them as ``G u <= g`` (up to
``CLFConfig.max_extra_rows``; each D-CBF ``Lf h + Lg h u + eps + alpha(h) >= 0`` becomes
``-Lg h u <= Lf h + eps + alpha(h)``). The package's zone filter (``control.filter``) instead
applies CBFs to the nominal input in its own QP.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from zcbf_gym.common.robot_spec import RobotSpec
from zcbf_gym.common.validation import (
    POSITIVE,
    check_typed_fields,
)

logger = logging.getLogger(__name__)

_ACCEPTED = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)


@dataclass(frozen=True)
class CLFConfig:
    """Parameters of the CLF-QP.

    Args:
        decay_rate: c3 [1/s] (> 0): the CLF asks for ``dV/dt <= -c3 V``.
        slack_weight: p (> 0): price of relaxing the CLF row (normalized input^2 per
            (m^2/s)^2). The achieved decay is ``c3 V |Lg V|^2 / (|Lg V|^2 + 1/p)`` (weighted
            norm), and ``|Lg V|^2 ~ V``, so convergence slows once V is below ~1/p.
        lookahead: L [m] (> 0): V acts on the look-ahead point; the robot centre settles L
            behind the goal along its final heading.
        max_extra_rows: capacity for caller rows ``G u <= g`` (>= 0), fixed at setup.
        tolerance: OSQP absolute and relative tolerance (> 0); solutions are polished.
    """

    decay_rate: float = 1.0
    slack_weight: float = 1.0e4
    lookahead: float = 0.05
    max_extra_rows: int = 0
    tolerance: float = 1e-9

    def __post_init__(self) -> None:
        positive = ("decay_rate", "slack_weight", "lookahead", "tolerance")
        check_typed_fields(
            self, {**dict.fromkeys(positive, POSITIVE), "max_extra_rows": {"low": 0}}
        )


@dataclass(frozen=True)
class CLFSolution:
    """One CLF-QP solve.

    Attributes:
        u: ``(v [m/s], w [rad/s])``, in U (zero when the QP failed).
        delta: CLF slack at the solution [m^2/s].
        value: V = ||z - goal||^2 [m^2] at the current pose.
        success: OSQP returned solved (or solved inaccurate).
        status: OSQP status text.
    """

    u: np.ndarray
    delta: float
    value: float
    success: bool
    status: str


class CLFController:
    """The CLF-QP, set up once in OSQP and updated in place on every call.

    Args:
        robot: input set ``A u <= b`` (box rows as bounds, extra rows as constraints).
        config: defaults to ``CLFConfig()``.
    """

    def __init__(self, robot: RobotSpec, config: CLFConfig | None = None) -> None:
        self.robot = robot
        self.config = CLFConfig() if config is None else config
        A, b = robot.input_set
        extra_A, extra_b = A[4:], b[4:]
        self._first_caller_row = 3 + len(extra_b)
        n_rows = self._first_caller_row + self.config.max_extra_rows
        # Row 0: CLF; rows 1-2: the input box; then the robot's extra half-planes; then the
        # caller's rows. Every (v, w) entry is structural so Ax can be updated in place.
        self._matrix = np.zeros((n_rows, 3))
        self._matrix[0, 2] = -1.0
        self._matrix[1, 0] = self._matrix[2, 1] = 1.0
        self._matrix[3 : self._first_caller_row, :2] = extra_A
        pattern = np.zeros((n_rows, 3), dtype=bool)
        pattern[:, :2] = True
        pattern[0, 2] = True
        template = sp.csc_matrix(pattern.astype(float))
        self._rows = template.indices.copy()
        self._cols = np.repeat(np.arange(3), np.diff(template.indptr))
        self._lower = np.full(n_rows, -np.inf)
        self._upper = np.full(n_rows, np.inf)
        self._lower[1:3], self._upper[1:3] = robot.u_low, robot.u_high
        self._upper[3 : self._first_caller_row] = extra_b
        scale = np.array([robot.v_max, robot.w_max])
        cost = np.array([*(2.0 / scale**2), 2.0 * self.config.slack_weight])
        template.data = self._matrix[self._rows, self._cols]
        self._solver = osqp.OSQP()
        self._solver.setup(
            P=sp.csc_matrix(np.diag(cost)), q=np.zeros(3), A=template, l=self._lower,
            u=self._upper, verbose=False, eps_abs=self.config.tolerance,
            eps_rel=self.config.tolerance, polishing=True, max_iter=10000,
        )  # fmt: skip

    def lyapunov(self, pose: np.ndarray, goal: np.ndarray) -> tuple[float, np.ndarray]:
        """``(V, Lg V)`` at ``pose`` (x, y, theta) for ``goal`` (x, y); Lf V = 0."""
        L = self.config.lookahead
        c, s = np.cos(pose[2]), np.sin(pose[2])
        error = np.array([pose[0] + L * c - goal[0], pose[1] + L * s - goal[1]])
        jacobian = np.array([[c, -L * s], [s, L * c]])
        return float(error @ error), 2.0 * error @ jacobian

    def solve(
        self,
        pose: np.ndarray,
        goal: np.ndarray,
        extra_matrix: np.ndarray | None = None,
        extra_bound: np.ndarray | None = None,
    ) -> CLFSolution:
        """Solve the QP at ``pose`` toward ``goal`` (same frame, [m, m, rad] / [m, m]).

        Args:
            pose: ``(x, y, theta)``.
            goal: ``(x, y)``.
            extra_matrix: optional ``(k, 2)`` rows G with ``G u <= extra_bound``,
                ``k <= max_extra_rows`` (for example D-CBF rows).
            extra_bound: ``(k,)`` right-hand sides.
        """
        pose = np.asarray(pose, dtype=np.float64)
        goal = np.asarray(goal, dtype=np.float64)
        if pose.shape != (3,) or goal.shape != (2,):
            raise ValueError(f"pose must be (3,) and goal (2,), got {pose.shape}, {goal.shape}")
        value, lg_v = self.lyapunov(pose, goal)
        self._matrix[0, :2] = lg_v
        self._upper[0] = -self.config.decay_rate * value
        self._set_caller_rows(extra_matrix, extra_bound)
        self._solver.update(Ax=self._matrix[self._rows, self._cols], l=self._lower, u=self._upper)
        result = self._solver.solve(raise_error=False)
        status = result.info.status_val
        if status not in _ACCEPTED or not np.all(np.isfinite(result.x)):
            logger.debug("CLF-QP failed (%s); braking", result.info.status)
            return CLFSolution(np.zeros(2), np.nan, value, False, str(result.info.status))
        u = np.clip(result.x[:2], self.robot.u_low, self.robot.u_high)
        u = self.robot.scale_into_input_set(u)
        return CLFSolution(u, float(result.x[2]), value, True, str(result.info.status))

    def _set_caller_rows(self, matrix: np.ndarray | None, bound: np.ndarray | None) -> None:
        first, capacity = self._first_caller_row, self.config.max_extra_rows
        self._matrix[first:, :2] = 0.0
        self._upper[first:] = np.inf
        if matrix is None and bound is None:
            return
        matrix = np.asarray(matrix, dtype=np.float64).reshape(-1, 2)
        bound = np.asarray(bound, dtype=np.float64).reshape(-1)
        if len(matrix) != len(bound) or len(matrix) > capacity:
            raise ValueError(
                f"extra_matrix (k, 2) and extra_bound (k,) need equal k <= max_extra_rows="
                f"{capacity}, got {matrix.shape} and {bound.shape}"
            )
        self._matrix[first : first + len(matrix), :2] = matrix
        self._upper[first : first + len(bound)] = bound
