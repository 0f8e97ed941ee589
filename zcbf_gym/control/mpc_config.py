"""Configuration and result types of the receding-horizon controllers (:mod:`mpc`).

:class:`MPCConfig` (horizon, weights, solver), :class:`MPCSolution` (one solve's input and
plan) and the sizes of the NLP's blocks shared by the problem construction
(:mod:`mpc_model`), the start guesses (:mod:`mpc_guess`) and the solver (:mod:`mpc_problem`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from zcbf_gym.common.validation import (
    NON_NEGATIVE,
    POSITIVE,
    check_choice,
    check_str,
    check_typed_fields,
)

SOLVERS = ("fatrop", "ipopt", "sqpmethod")
STATE_SIZE = 5  # (x, y, theta, v_prev, w_prev)
INPUT_SIZE = 2
ELLIPSE_SIZE = 5  # (x_c, y_c, a, b, theta_ob)
REAL_BOUNDS: dict[str, Mapping[str, Any]] = {
    "dt": POSITIVE,
    "tolerance": POSITIVE,
    "reference_weight": POSITIVE,
    "position_weight": NON_NEGATIVE,
    "heading_weight": NON_NEGATIVE,
    "terminal_weight": NON_NEGATIVE,
    "input_weight": NON_NEGATIVE,
    "input_rate_weight": NON_NEGATIVE,
    "reverse_weight": NON_NEGATIVE,
    "lookahead": NON_NEGATIVE,
    "dcbf_decay": {"low": 0.0, "high": 1.0, "low_inclusive": False},
}
"""Bounds of MPCConfig's real fields (all finite; see
:func:`~zcbf_gym.common.validation.check_typed_fields`)."""


@dataclass(frozen=True)
class MPCConfig:
    """Horizon, weights and solver of the receding-horizon controllers.

    Inputs enter the costs normalized by ``(v_max, w_max)``, so the input weights are
    dimensionless; position weights are per m^2.

    Args:
        horizon: number of steps N (>= 1).
        dt: step length [s] (> 0); should equal the control period.
        position_weight: stage cost on ||p_k - goal||^2, k = 1..N-1 [1/m^2] (>= 0).
        heading_weight: stage cost on the goal's lateral offset in the robot frame,
            ``(-sin th (g_x - x) + cos th (g_y - y))^2`` [1/m^2] (>= 0); zero when the robot
            faces the goal (or away from it). Off by default: it makes the robot face the goal
            and so deadlock in front of obstacles sooner.
        terminal_weight: cost on ||p_N - goal||^2 [1/m^2] (>= 0).
        input_weight: goal mode: cost on ||u_k / u_max||^2 (>= 0).
        input_rate_weight: cost on ||(u_k - u_{k-1}) / u_max||^2 (>= 0); u_{-1} is the last
            applied input.
        reverse_weight: goal mode: cost on ``(min(v_k, 0) / v_max)^2`` (>= 0). Without it the
            MPC reverses toward any goal behind the robot, for metres: the LiDAR sees all
            around, but a robot driving backwards past obstacles keeps the safety filter's
            look-ahead point on the wrong side and deadlocks the backup far more often
            (measured on paper-static-10). Turning on the spot first costs about a second.
        reference_weight: filter mode (no goal): cost on ||(u_k - u_ref) / u_max||^2 (> 0).
        dcbf_decay: gamma of the discrete D-CBF, in (0, 1]; smaller is more cautious.
        lookahead: L [m] (>= 0): barriers act on z = p + L (cos th, sin th), and the clearance
            grows by L so the body stays covered (docs/method.md section 3).
        solver: one of ``SOLVERS``.
        max_iterations: solver iteration limit (>= 1).
        tolerance: solver convergence tolerance (> 0).
        qp_solver: QP solver of ``sqpmethod`` (a CasADi conic plugin).
        jit: build the compiled NLP functions (:mod:`~zcbf_gym.control.mpc_compile`) when
            the on-disk cache lacks them: tens of seconds once per machine and problem
            structure (~35 s at 8 obstacle slots), needs a C compiler. Either way a solver
            uses them when the cache holds them: they give the same numbers bit for bit and
            are ~2.5x faster (``SafeMPC.compiled`` tells which one a solver evaluates).
        backend: ``"numba"`` (compiled start-guess rollouts, :mod:`kernels`) or ``"numpy"``
            (the Python reference); ``FilterConfig.backend`` sets it for the backup MPC.
    """

    horizon: int = 20
    dt: float = 0.1
    position_weight: float = 1.0
    heading_weight: float = 0.0
    terminal_weight: float = 5.0
    input_weight: float = 0.01
    input_rate_weight: float = 0.05
    reverse_weight: float = 10.0
    reference_weight: float = 1.0
    dcbf_decay: float = 0.2
    lookahead: float = 0.05
    solver: str = "fatrop"
    max_iterations: int = 100
    tolerance: float = 1e-6
    qp_solver: str = "qpoases"
    jit: bool = False
    backend: str = "numba"

    def __post_init__(self) -> None:
        check_typed_fields(
            self, REAL_BOUNDS | {"horizon": {"low": 1}, "max_iterations": {"low": 1}}
        )
        check_choice("MPCConfig", "backend", self.backend, ("numba", "numpy"))
        check_choice("MPCConfig", "solver", self.solver, SOLVERS)
        check_str("MPCConfig", "qp_solver", self.qp_solver)
        if self.solver == "fatrop" and not ca.has_nlpsol("fatrop"):
            raise ValueError("MPCConfig.solver 'fatrop' is not available in this CasADi build")
        if self.solver == "sqpmethod" and not ca.has_conic(self.qp_solver):
            raise ValueError(f"MPCConfig.qp_solver {self.qp_solver!r} is not available")


@dataclass(frozen=True)
class MPCSolution:
    """One solve: the first input to apply and the predicted plan.

    Attributes:
        u: input to apply now ``(v [m/s], w [rad/s])``, always inside the box of U.
        success: the solver converged. If False, ``inputs``/``states`` are the documented
            fallback named by ``fallback`` (never an unconverged iterate).
        status: the solver's return status (or the exception text).
        solve_time: wall time of the whole call [s].
        states: predicted poses ``(N+1, 3)`` [m, m, rad], row 0 the current pose.
        inputs: planned inputs ``(N, 2)``.
        iterations: solver iterations (0 when the solver raised).
        fallback: ``"none"``, ``"shifted_plan"`` (the last successful plan, advanced one step
            per failed call) or ``"brake"`` (zero input).
        capped: the solver stopped at ``MPCConfig.max_iterations`` without converging.
    """

    u: np.ndarray
    success: bool
    status: str
    solve_time: float
    states: np.ndarray
    inputs: np.ndarray
    iterations: int = 0
    fallback: str = "none"
    capped: bool = False
