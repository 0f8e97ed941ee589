"""The CBF safety QP (OSQP, set up once, updated per step) and its safe fallback.

``u_s = argmin (u - u_nom)^T W (u - u_nom)`` subject to ``A u <= b`` (the input set) and
``Lg h_i u >= rhs_i`` for every active obstacle, with ``rhs_i = -(eps_i + gamma h_i)``.

The OSQP problem has a fixed shape: the input rows followed by ``max_constraints`` CBF rows.
Every row stores both columns explicitly (zeros included), so ``update(Ax=...)`` never
changes the sparsity pattern; unused CBF rows get bounds ``[-inf, inf]``.

Fallback (never raises): when OSQP reports anything but ``solved``, or its answer violates a
constraint by more than ``feasibility_tolerance``, we solve the LP
``max_{u in U} min_i (Lg h_i u - rhs_i)`` with HiGHS (scipy.optimize.linprog): the input
that maximizes the smallest CBF-condition margin ``dh_i/dt + gamma h_i``. It satisfies every
condition whenever that is possible, and otherwise violates the worst one the least (the
most critical obstacle, where ``gamma h_i`` is smallest, gets the most of the robot's
authority). If the LP fails too, the robot brakes (``u = 0``, always in U).
"""

from __future__ import annotations

import itertools
import logging
import time as _time
from typing import NamedTuple

import numpy as np
import osqp
import scipy.sparse as sp
from scipy.optimize import linprog

logger = logging.getLogger(__name__)

STATUS_OK = "ok"
STATUS_INFEASIBLE = "qp-infeasible-fallback"
STATUS_FAILED = "qp-failed-fallback"
STATUS_BRAKE = "qp-fallback-brake"
QP_STATUSES = (STATUS_OK, STATUS_INFEASIBLE, STATUS_FAILED, STATUS_BRAKE)
# Rows (smallest slack first) whose active subsets are tried when certifying an ADMM iterate.
_CERTIFY_ROWS = 4


class QPResult(NamedTuple):
    """Outcome of one safety-QP step.

    Attributes:
        u: the safe input ``(v [m/s], w [rad/s])``, always in U.
        status: ``"ok"``, ``"qp-infeasible-fallback"``, ``"qp-failed-fallback"`` or
            ``"qp-fallback-brake"``.
        solve_time: wall time of the solve, fallback included [s].
        n_dropped: constraints beyond ``max_constraints`` that were left out.
        osqp_status: OSQP's own status string ("" if OSQP was not called).
    """

    u: np.ndarray
    status: str
    solve_time: float
    n_dropped: int
    osqp_status: str


def project_to_input_set(u: np.ndarray, A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Scale ``u`` toward 0 (which is in U) until ``A u <= b`` holds.

    This removes solver round-off (OSQP is feasible to its tolerance, not exactly) and keeps
    ``u*``, a convex combination of two points of U, inside U exactly.
    """
    load = A @ u
    if not (load > b).any():  # the usual case, without the scaling's array operations
        return u * 1.0
    # Every row is divided, also those np.where discards: a subnormal load there overflows.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ratios = np.where(load > b, b / load, 1.0)
    scale = float(np.clip(ratios.min(), 0.0, 1.0))
    return u * scale


class SafetyQP:
    """Minimally invasive CBF-QP over the 2-D unicycle input, built once.

    Args:
        input_matrix: ``A`` of the input set ``A u <= b``, ``(k, 2)``.
        input_bound: ``b``, ``(k,)``, all >= 0 (``u = 0`` in U).
        max_constraints: number of padded CBF rows (active obstacles beyond it are dropped;
            callers pass the most critical first).
        input_weights: diagonal ``W`` of the objective, (weight of v, weight of w).
        eps_abs: OSQP absolute tolerance.
        eps_rel: OSQP relative tolerance.
        max_iter: OSQP iteration limit.
        polish: OSQP solution polishing (an active-set refinement: exact to round-off).
        feasibility_tolerance: largest accepted violation of any row [m/s or input units].
    """

    def __init__(
        self,
        input_matrix: np.ndarray,
        input_bound: np.ndarray,
        max_constraints: int,
        input_weights: tuple[float, float] = (1.0, 1.0),
        eps_abs: float = 1e-6,
        eps_rel: float = 1e-6,
        max_iter: int = 4000,
        polish: bool = True,
        feasibility_tolerance: float = 1e-6,
    ) -> None:
        self._A_input = np.asarray(input_matrix, dtype=np.float64)
        self._b_input = np.asarray(input_bound, dtype=np.float64)
        self._n_input = self._A_input.shape[0]
        self.max_constraints = int(max_constraints)
        self._weights = np.asarray(input_weights, dtype=np.float64)
        self.feasibility_tolerance = float(feasibility_tolerance)
        m = self._n_input + self.max_constraints
        self._A = np.zeros((m, 2))
        self._A[: self._n_input] = self._A_input
        self._lower = np.full(m, -np.inf)
        self._upper = np.full(m, np.inf)
        self._upper[: self._n_input] = self._b_input
        self._q = np.zeros(2)
        self._settings = dict(eps_abs=eps_abs, eps_rel=eps_rel, max_iter=max_iter,
                              polishing=polish)  # fmt: skip
        self.reset()

    def reset(self) -> None:
        """Set OSQP up afresh (call at episode start).

        OSQP carries its warm start (primal and dual iterates) and its adapted step size
        ``rho`` from one solve to the next, so the same rows gave different answers after
        another episode (measured: episodes diverged within 30 steps of exploration).
        ``update``/``warm_start`` cannot restore ``rho``; a new setup of this 2-variable
        problem is cheap and gives a solver identical to a new instance's.
        """
        m = self._n_input + self.max_constraints
        self._A[self._n_input :] = 0.0  # the data of a new instance's setup
        self._lower.fill(-np.inf)
        self._q.fill(0.0)
        # Dense CSC with explicit zeros: the pattern stays fixed whatever the values.
        indptr = np.array([0, m, 2 * m])
        indices = np.tile(np.arange(m), 2)
        A_csc = sp.csc_matrix((self._A.T.ravel(), indices, indptr), shape=(m, 2))
        P = sp.csc_matrix(np.diag(2.0 * self._weights))
        self._solver = osqp.OSQP()
        self._solver.setup(
            P, self._q, A_csc, self._lower, self._upper, verbose=False, warm_starting=True,
            **self._settings,
        )  # fmt: skip

    def solve(self, u_nominal: np.ndarray, lg: np.ndarray, rhs: np.ndarray) -> QPResult:
        """Solve for ``u_s`` given CBF rows ``lg @ u >= rhs`` (most critical rows first).

        Never raises: bad numbers end in the fallback (see module docstring).

        Args:
            u_nominal: nominal input ``(v, w)``, assumed in U.
            lg: ``Lg h`` rows, ``(n, 2)``.
            rhs: lower bounds ``-(eps + gamma h)``, ``(n,)``.
        """
        start = _time.perf_counter()
        n = min(lg.shape[0], self.max_constraints)
        n_dropped = lg.shape[0] - n
        rows = slice(self._n_input, self._n_input + n)
        self._A[self._n_input :] = 0.0
        self._lower[self._n_input :] = -np.inf
        self._A[rows] = lg[:n]
        self._lower[rows] = rhs[:n]
        np.multiply(-2.0 * self._weights, u_nominal, out=self._q)
        osqp_status = ""
        if not (
            np.all(np.isfinite(lg[:n])) and np.all(np.isfinite(rhs[:n]))
            and np.all(np.isfinite(u_nominal))
        ):  # fmt: skip
            return QPResult(np.zeros(2), STATUS_BRAKE, _time.perf_counter() - start, n_dropped, "")
        if self._violation(u_nominal, lg[:n], rhs[:n]) <= 0.0:
            # u_nom is feasible, hence the minimizer: skip OSQP (which would also print
            # "Polishing not needed" from C, whatever its verbose flag).
            return QPResult(
                u_nominal.copy(), STATUS_OK, _time.perf_counter() - start, n_dropped, ""
            )
        try:
            self._solver.update(q=self._q, l=self._lower, u=self._upper, Ax=self._A.T.ravel())
            result = self._solver.solve(raise_error=False)
            osqp_status = str(result.info.status)
            u = np.asarray(result.x, dtype=np.float64)
            solved = result.info.status_val == osqp.SolverStatus.OSQP_SOLVED
        except Exception:  # a control step must not crash: fall back below
            logger.exception("OSQP failed inside the control loop")
            u, solved = np.full(2, np.nan), False
        if solved and np.all(np.isfinite(u)):
            u = project_to_input_set(u, self._A_input, self._b_input)
            if self._violation(u, lg[:n], rhs[:n]) <= self.feasibility_tolerance:
                return QPResult(u, STATUS_OK, _time.perf_counter() - start, n_dropped, osqp_status)
        if "infeasible" in osqp_status:
            status = STATUS_INFEASIBLE
        else:
            # ADMM can stall on thin feasible sets (max_iter). Its iterate still points at
            # the active constraints: certify the exact optimum from nearby active sets.
            certified = self._certify(u, u_nominal, lg[:n], rhs[:n])
            if certified is not None:
                return QPResult(
                    certified, STATUS_OK, _time.perf_counter() - start, n_dropped, osqp_status
                )
            status = STATUS_FAILED
        u, brake = self.fallback(lg[:n], rhs[:n])
        if brake:
            status = STATUS_BRAKE
        return QPResult(u, status, _time.perf_counter() - start, n_dropped, osqp_status)

    def _certify(
        self, guess: np.ndarray, u_nominal: np.ndarray, lg: np.ndarray, rhs: np.ndarray
    ) -> np.ndarray | None:
        """Exact KKT point over active sets drawn from the rows closest to ``guess``, or None.

        With ``G u <= g`` (input rows and ``-lg u <= -rhs``) and the active set ``S``
        (at most 2 independent rows in 2-D), ``u = u_nom - W^-1 G_S^T lam`` with
        ``G_S W^-1 G_S^T lam = G_S u_nom - g_S``; feasibility and ``lam >= 0`` certify
        the global optimum of this convex QP.
        """
        if not np.all(np.isfinite(guess)):
            guess = u_nominal
        G = np.vstack((self._A_input, -lg))
        g = np.concatenate((self._b_input, -rhs))
        closest = np.argsort(g - G @ guess, kind="stable")[:_CERTIFY_ROWS]
        w_inv = 1.0 / self._weights
        subsets = [(i,) for i in closest] + list(itertools.combinations(closest, 2))
        for subset in subsets:
            rows = G[list(subset)]
            gram = (rows * w_inv) @ rows.T
            if abs(np.linalg.det(gram)) < 1e-12:
                continue
            lam = np.linalg.solve(gram, rows @ u_nominal - g[list(subset)])
            u = u_nominal - w_inv * (rows.T @ lam)
            if np.all(lam >= -1e-12) and np.max(G @ u - g) <= 0.1 * self.feasibility_tolerance:
                return project_to_input_set(u, self._A_input, self._b_input)
        return None

    def _violation(self, u: np.ndarray, lg: np.ndarray, rhs: np.ndarray) -> float:
        worst = float(np.max(self._A_input @ u - self._b_input, initial=0.0))
        if lg.shape[0]:
            worst = max(worst, float(np.max(rhs - lg @ u)))
        return worst

    def fallback(self, lg: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, bool]:
        """``argmax_{u in U} min_i (lg_i u - rhs_i)``; ``(u, braked)`` with ``u = 0`` on failure."""
        if lg.shape[0] == 0 or not (np.all(np.isfinite(lg)) and np.all(np.isfinite(rhs))):
            return np.zeros(2), True
        n = lg.shape[0]
        # Variables (v, w, t): maximize t s.t. A u <= b and t - lg_i u <= -rhs_i.
        A_ub = np.vstack(
            (
                np.column_stack((self._A_input, np.zeros(self._n_input))),
                np.column_stack((-lg, np.ones(n))),
            )
        )
        b_ub = np.concatenate((self._b_input, -rhs))
        try:
            res = linprog(
                np.array([0.0, 0.0, -1.0]),
                A_ub=A_ub,
                b_ub=b_ub,
                bounds=[(None, None)] * 3,
                method="highs",
            )
        except Exception:
            logger.exception("fallback LP failed inside the control loop")
            return np.zeros(2), True
        if res.status != 0 or res.x is None or not np.all(np.isfinite(res.x)):
            return np.zeros(2), True
        return project_to_input_set(res.x[:2], self._A_input, self._b_input), False
