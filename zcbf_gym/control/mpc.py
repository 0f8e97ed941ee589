"""CasADi receding-horizon controllers: the nominal goal-seeking MPC and the D-CBF MPC.

Both solve the paper's problem (eq. mpc) for the unicycle with the exact arc discretization of
:func:`zcbf_gym.common.unicycle_step`, so the prediction matches the simulator's plant.
:class:`SafeMPC` adds the discrete D-CBF of NOTES.md section 3 on each predicted ellipse,

    h(x_{k+1}, E_{k+1}) >= (1 - gamma) h(x_k, E_k),   k = 0..N-1,

with h the corrected Z-CBF-MBE barrier on the look-ahead point (:func:`ellipse_barrier`).
The row for step k is written as a function of ``(x_k, u_k)`` only, substituting
``x_{k+1} = F(x_k, u_k)``, so every constraint belongs to one stage: that is the structure
FATROP's Riccati solver needs (manual ``structure_detection``: decision vector
``[x_0, u_0, x_1, u_1, ..., x_N]``, rows ``[x_{k+1} - F(x_k, u_k); path rows of stage k]``).
The state is ``(x, y, theta, v_prev, w_prev)``: carrying the previous input makes the input-rate
cost stage-local as well. The solver is built once per instance; each call only changes
parameters, bounds and the warm start.

Solver choice, measured with ``scripts/benchmark_mpc.py`` (horizon 20, closed loop through
static ellipses, warm-started, median CPU time of the call; on a shared 2-core machine under
load ~3.5, where wall times were 2-3x larger, so treat as rough and re-measure):

==========================  ===========  ==========
solver, 5 obstacles         CPU / call   iterations
==========================  ===========  ==========
fatrop (default)            7.0 ms       8
ipopt (MUMPS)               9.2 ms       6
sqpmethod + qpOASES         11.3 ms      2
fatrop, ``jit=True``        ~1.9 ms      9 (build ~30 s; prototype run)
==========================  ===========  ==========

In a quieter earlier run of the same formulation FATROP took ~4 ms. With FATROP the CPU time
per call was 1.1 ms (NominalMPC), 3.7 / 7.0 / 11.4 / 18.7 / 41 ms for 1 / 5 / 10 / 20 / 50
obstacle slots: evaluating the exact Lagrangian Hessian of the barrier rows (CasADi's SX virtual
machine) dominates and grows linearly with the slots, active or not. FATROP reads only the
primal warm start through CasADi's interface; IPOPT and sqpmethod also use the shifted duals.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from zcbf_gym.common.robot_spec import RobotSpec
from zcbf_gym.control.barriers import polar_radius

logger = logging.getLogger(__name__)

SOLVERS = ("fatrop", "ipopt", "sqpmethod")
STATE_SIZE = 5  # (x, y, theta, v_prev, w_prev)
INPUT_SIZE = 2
ELLIPSE_SIZE = 5  # (x_c, y_c, a, b, theta_ob)
# Guards sqrt() at the ellipse centre (||z - c|| = 0) so h and its derivatives stay finite.
_DISTANCE_EPS_SQ = 1e-12
# Unused obstacle slots are parked this far from the robot (their rows are also unbounded).
_PARKING_OFFSET = 1.0e3
_SINC_SMALL_SQ = 1e-8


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
            grows by L so the body stays covered (NOTES.md section 3).
        solver: one of ``SOLVERS``.
        max_iterations: solver iteration limit (>= 1).
        tolerance: solver convergence tolerance (> 0).
        qp_solver: QP solver of ``sqpmethod`` (a CasADi conic plugin).
        jit: compile the NLP functions with the system C compiler (about 2x faster solves,
            tens of seconds to build; needs a compiler at run time).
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

    def __post_init__(self) -> None:
        for name in ("horizon", "max_iterations"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
                raise ValueError(f"MPCConfig.{name} must be an int >= 1, got {value!r}")
        for name in ("dt", "tolerance", "reference_weight"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"MPCConfig.{name} must be finite and > 0, got {value}")
        for name in (
            "position_weight",
            "heading_weight",
            "terminal_weight",
            "input_weight",
            "input_rate_weight",
            "reverse_weight",
            "lookahead",
        ):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"MPCConfig.{name} must be finite and >= 0, got {value}")
        if not (0.0 < self.dcbf_decay <= 1.0):
            raise ValueError(f"MPCConfig.dcbf_decay must be in (0, 1], got {self.dcbf_decay}")
        if self.solver not in SOLVERS:
            raise ValueError(f"MPCConfig.solver must be one of {SOLVERS}, got {self.solver!r}")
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
    """

    u: np.ndarray
    success: bool
    status: str
    solve_time: float
    states: np.ndarray
    inputs: np.ndarray
    iterations: int = 0
    fallback: str = "none"


def _sinc(x: ca.SX) -> ca.SX:
    """sin(x)/x with its Taylor limit near 0 (the unselected branch never divides by 0)."""
    small = x * x < _SINC_SMALL_SQ
    safe = ca.if_else(small, 1.0, x)
    return ca.if_else(small, 1.0 - x * x / 6.0, ca.sin(safe) / safe)


def unicycle_transition(state: ca.SX, u: ca.SX, dt: float) -> ca.SX:
    """Exact arc step of the 5-state model (same motion as ``unicycle_step``).

    The chord of the arc has length ``v dt sinc(w dt / 2)`` and heading ``th + w dt / 2``.
    """
    dtheta = u[1] * dt
    chord = u[0] * dt * _sinc(0.5 * dtheta)
    mid = state[2] + 0.5 * dtheta
    return ca.vertcat(
        state[0] + chord * ca.cos(mid),
        state[1] + chord * ca.sin(mid),
        state[2] + dtheta,
        u[0],
        u[1],
    )


def ellipse_barrier(pose: ca.SX, ellipse: ca.SX, clearance: ca.SX, lookahead: float) -> ca.SX:
    """h = ||z - c|| - l(Theta) - clearance - L on the look-ahead point z (symbolic).

    ``l(Theta) = a b / sqrt(b^2 cos^2 Theta + a^2 sin^2 Theta)`` (NOTES.md erratum). With
    ``d = z - c`` rotated into the ellipse frame as ``(e_x, e_y)``, ``cos Theta = e_x / ||d||``,
    so ``l = a b ||d|| / sqrt(b^2 e_x^2 + a^2 e_y^2)``: no atan2, exact derivatives.

    Args:
        pose: ``(x, y, theta, ...)``; only the first three entries are used.
        ellipse: ``(x_c, y_c, a, b, theta_ob)``.
        clearance: R_safe + robot radius [m].
        lookahead: L [m].
    """
    zx = pose[0] + lookahead * ca.cos(pose[2]) - ellipse[0]
    zy = pose[1] + lookahead * ca.sin(pose[2]) - ellipse[1]
    cos_ob, sin_ob = ca.cos(ellipse[4]), ca.sin(ellipse[4])
    ex = cos_ob * zx + sin_ob * zy
    ey = cos_ob * zy - sin_ob * zx
    a, b = ellipse[2], ellipse[3]
    distance = ca.sqrt(zx * zx + zy * zy + _DISTANCE_EPS_SQ)
    scaled = ca.sqrt(b * b * ex * ex + a * a * ey * ey + _DISTANCE_EPS_SQ)
    return distance * (1.0 - a * b / scaled) - clearance - lookahead


def _arc_step(
    x: float, y: float, theta: float, v: float, w: float, dt: float
) -> tuple[float, float, float]:
    """:func:`~zcbf_gym.common.unicycle_step` on Python floats (same formula, same branch)."""
    dtheta = w * dt
    if abs(dtheta) < 1e-9:
        forward = v * dt * (1.0 - dtheta * dtheta / 6.0)
        lateral = v * dt * (dtheta / 2.0)
    else:
        forward = v / w * math.sin(dtheta)
        lateral = v / w * 2.0 * math.sin(0.5 * dtheta) ** 2
    c, s = math.cos(theta), math.sin(theta)
    return x + forward * c - lateral * s, y + forward * s + lateral * c, theta + dtheta


def _as_vector(value: object, size: int, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be a finite array of shape ({size},), got {value!r}")
    return array


class _RecedingHorizonProblem:
    """The parametric NLP, its solver, the warm start and the fallback plan (shared code).

    Parameters ``p = [goal (2), u_ref (2), goal_on (1), clearance (1), ellipses (M, N+1, 5)]``;
    the initial state ``(pose, u_prev)`` is imposed through equal bounds on ``x_0``.
    """

    def __init__(self, robot: RobotSpec, config: MPCConfig, max_obstacles: int) -> None:
        if not isinstance(max_obstacles, (int, np.integer)) or max_obstacles < 0:
            raise ValueError(f"max_obstacles must be an int >= 0, got {max_obstacles!r}")
        self.robot, self.config, self.max_obstacles = robot, config, int(max_obstacles)
        A, b = robot.input_set
        self._extra_A, self._extra_b = A[4:], b[4:]  # the box rows become variable bounds
        n, m = config.horizon, self.max_obstacles
        self._stage_vars = STATE_SIZE + INPUT_SIZE
        self._stage_rows = STATE_SIZE + len(self._extra_b) + m
        self._solver = self._build_solver()
        self._allocate_buffers()
        self.reset()
        logger.debug("built %s MPC: N=%d, %d obstacle slots", config.solver, n, m)

    # ---- construction -------------------------------------------------------------------
    def _build_nlp(self) -> dict[str, ca.SX]:
        cfg, n, m = self.config, self.config.horizon, self.max_obstacles
        scale = ca.DM([self.robot.v_max, self.robot.w_max])
        goal, u_ref = ca.SX.sym("goal", 2), ca.SX.sym("u_ref", 2)
        goal_on, clearance = ca.SX.sym("goal_on"), ca.SX.sym("clearance")
        ellipses = ca.SX.sym("ellipses", ELLIPSE_SIZE * (n + 1) * max(m, 1))
        states = [ca.SX.sym(f"x{k}", STATE_SIZE) for k in range(n + 1)]
        inputs = [ca.SX.sym(f"u{k}", INPUT_SIZE) for k in range(n)]

        def ellipse(i: int, k: int) -> ca.SX:
            start = ELLIPSE_SIZE * (i * (n + 1) + k)
            return ellipses[start : start + ELLIPSE_SIZE]

        variables, rows, cost = [], [], 0.0
        for k in range(n):
            x, u = states[k], inputs[k]
            x_next = unicycle_transition(x, u, cfg.dt)
            variables += [x, u]
            rows.append(states[k + 1] - x_next)
            if len(self._extra_b):
                rows.append(ca.mtimes(ca.DM(self._extra_A), u))
            rows += [
                ellipse_barrier(x_next, ellipse(i, k + 1), clearance, cfg.lookahead)
                - (1.0 - cfg.dcbf_decay)
                * ellipse_barrier(x, ellipse(i, k), clearance, cfg.lookahead)
                for i in range(m)
            ]
            u_n = u / scale
            cost += cfg.input_rate_weight * ca.sumsqr((u - x[3:5]) / scale)
            cost += goal_on * cfg.input_weight * ca.sumsqr(u_n)
            cost += goal_on * cfg.reverse_weight * ca.fmin(u_n[0], 0.0) ** 2
            cost += (1 - goal_on) * cfg.reference_weight * ca.sumsqr(u_n - u_ref / scale)
            if k > 0:
                offset = goal - x[:2]
                lateral = ca.cos(x[2]) * offset[1] - ca.sin(x[2]) * offset[0]
                cost += goal_on * cfg.position_weight * ca.sumsqr(offset)
                cost += goal_on * cfg.heading_weight * lateral * lateral
        variables.append(states[n])
        cost += goal_on * cfg.terminal_weight * ca.sumsqr(states[n][:2] - goal)
        params = ca.vertcat(goal, u_ref, goal_on, clearance, ellipses)
        return {"x": ca.vertcat(*variables), "f": cost, "g": ca.vertcat(*rows), "p": params}

    def _solver_options(self) -> tuple[str, dict]:
        cfg, n = self.config, self.config.horizon
        common: dict = {"expand": True, "print_time": False, "error_on_fail": False}
        if cfg.jit:
            common.update({"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O1"]}})
        if cfg.solver == "fatrop":
            ng = self._stage_rows - STATE_SIZE
            common.update(
                {
                    "structure_detection": "manual",
                    "N": n,
                    "nx": [STATE_SIZE] * (n + 1),
                    "nu": [INPUT_SIZE] * n + [0],
                    "ng": [ng] * n + [0],
                    # A small initial barrier parameter suits the warm (shifted) primal guess.
                    "fatrop": {
                        "print_level": 0,
                        "tol": cfg.tolerance,
                        "max_iter": cfg.max_iterations,
                        "mu_init": 1e-2,
                        "bound_push": 1e-3,
                        "bound_frac": 1e-3,
                    },
                }
            )
            return "fatrop", common
        if cfg.solver == "ipopt":
            common["calc_lam_p"] = False
            common["ipopt"] = {
                "print_level": 0,
                "sb": "yes",
                "tol": cfg.tolerance,
                "acceptable_tol": max(cfg.tolerance, 1e-4),
                "max_iter": cfg.max_iterations,
                "warm_start_init_point": "yes",
                "warm_start_bound_push": 1e-6,
                "warm_start_mult_bound_push": 1e-6,
                "mu_init": 1e-3,
            }
            return "ipopt", common
        qp_options: dict = {"error_on_fail": False}
        if cfg.qp_solver == "qpoases":
            qp_options.update({"printLevel": "none", "sparse": True})
        common.update(
            {
                "qpsol": cfg.qp_solver,
                "qpsol_options": qp_options,
                "max_iter": cfg.max_iterations,
                "tol_pr": cfg.tolerance,
                "tol_du": cfg.tolerance,
                "print_header": False,
                "print_iteration": False,
                "print_status": False,
            }
        )
        return "sqpmethod", common

    def _build_solver(self) -> ca.Function:
        name, options = self._solver_options()
        return ca.nlpsol(f"mpc_{name}", name, self._build_nlp(), options)

    def _allocate_buffers(self) -> None:
        n, m = self.config.horizon, self.max_obstacles
        size_w = self._stage_vars * n + STATE_SIZE
        size_g = self._stage_rows * n
        self._params = np.zeros(self._solver.size1_in("p"))
        self._n_obstacles = 0
        self._ellipses = self._params[6:].reshape(max(m, 1), n + 1, ELLIPSE_SIZE)
        self._lbx, self._ubx = np.full(size_w, -np.inf), np.full(size_w, np.inf)
        stage_u = self._stage_vars * np.arange(n)[:, None] + STATE_SIZE + np.arange(2)
        self._lbx[stage_u] = self.robot.u_low
        self._ubx[stage_u] = self.robot.u_high
        self._lbg, self._ubg = np.zeros(size_g), np.zeros(size_g)
        extra = self._stage_rows * np.arange(n)[:, None] + STATE_SIZE
        extra = extra + np.arange(len(self._extra_b))
        self._lbg[extra], self._ubg[extra] = -np.inf, np.broadcast_to(self._extra_b, extra.shape)
        first_barrier = STATE_SIZE + len(self._extra_b)
        self._barrier_rows = self._stage_rows * np.arange(n)[:, None] + first_barrier
        self._barrier_rows = self._barrier_rows + np.arange(m)  # (N, M) row indices
        self._ubg[self._barrier_rows] = np.inf

    def reset(self) -> None:
        """Forget the warm start, the fallback plan and the remembered previous input."""
        self._warm: tuple[np.ndarray, np.ndarray] | None = None  # duals of the last success
        self._plan: np.ndarray | None = None  # inputs (N, 2) of the last successful solve
        self._last_inputs: np.ndarray | None = None  # inputs returned by the last call
        self._plan_age = 0
        self._u_previous = np.zeros(2)

    # ---- per-step -----------------------------------------------------------------------
    def _rollout(self, pose: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """Poses ``(N+1, 3)`` under ``inputs``: :func:`unicycle_step` in scalar ``math``.

        numpy on scalars cost ~7 us per step here, ``math`` ~1 us; the per-call guesses
        roll out three plans. ``tests/control/test_mpc.py`` checks it against unicycle_step.
        """
        dt = self.config.dt
        out = [(float(pose[0]), float(pose[1]), float(pose[2]))]
        x, y, theta = out[0]
        for v, w in inputs.tolist():
            x, y, theta = _arc_step(x, y, theta, v, w, dt)
            out.append((x, y, theta))
        return np.array(out)

    def _cold_input(
        self, pose: np.ndarray, goal: np.ndarray | None, u_reference: np.ndarray
    ) -> np.ndarray:
        """First guess without a previous plan: u_ref, or turn toward the goal and drive.

        At rest with u = 0 the position cost has a zero gradient for a goal straight to the
        side or behind (moving or turning alone does not change the distance to first order),
        so a cold start from zeros can stall there; a pursuit-like guess breaks that symmetry.
        """
        if goal is None:
            return np.clip(u_reference, self.robot.u_low, self.robot.u_high)
        dx, dy = goal[0] - pose[0], goal[1] - pose[1]
        c, s = np.cos(pose[2]), np.sin(pose[2])
        forward, lateral = c * dx + s * dy, c * dy - s * dx
        bearing = np.arctan2(lateral, forward)
        if abs(bearing) <= 0.5 * np.pi or self.config.reverse_weight == 0.0:
            u = np.array([0.5 * forward, 0.5 * self.robot.w_max * np.sin(bearing)])
        else:
            # Goal behind and reversing costly: turn on the spot. sin(bearing) would vanish
            # for a goal straight behind, the same zero-gradient trap as above.
            u = np.array([0.0, 0.5 * self.robot.w_max * (1.0 if bearing >= 0 else -1.0)])
        return self.robot.scale_into_input_set(np.clip(u, self.robot.u_low, self.robot.u_high))

    def _pursuit_inputs(self, pose: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Inputs of the pursuit law of :meth:`_cold_input` applied along its own rollout.

        Scalar ``math`` for speed (same law; extra input rows applied at the end).
        """
        cfg, robot = self.config, self.robot
        gx, gy = float(goal[0]), float(goal[1])
        x, y, theta = float(pose[0]), float(pose[1]), float(pose[2])
        v_low, v_high, w_max = float(robot.u_low[0]), robot.v_max, robot.w_max
        turn_only = cfg.reverse_weight > 0.0
        inputs = []
        for _ in range(cfg.horizon):
            dx, dy = gx - x, gy - y
            c, s = math.cos(theta), math.sin(theta)
            forward, lateral = c * dx + s * dy, c * dy - s * dx
            bearing = math.atan2(lateral, forward)
            if abs(bearing) <= 0.5 * math.pi or not turn_only:
                v, w = 0.5 * forward, 0.5 * w_max * math.sin(bearing)
            else:
                v, w = 0.0, 0.5 * w_max * (1.0 if bearing >= 0 else -1.0)
            v, w = min(max(v, v_low), v_high), min(max(w, -w_max), w_max)
            inputs.append((v, w))
            x, y, theta = _arc_step(x, y, theta, v, w, cfg.dt)
        inputs = np.array(inputs)
        if len(self._extra_b):
            inputs = np.array([robot.scale_into_input_set(u) for u in inputs])
        return inputs

    def _goal_cost(self, pose: np.ndarray, goal: np.ndarray, inputs: np.ndarray) -> float:
        """The goal-mode position, terminal and reverse costs of ``inputs`` from ``pose``."""
        cfg = self.config
        positions = self._rollout(pose, inputs)[:, :2]
        squared = np.sum((positions - goal) ** 2, axis=1)
        reverse = np.minimum(inputs[:, 0] / self.robot.v_max, 0.0)
        return float(cfg.position_weight * squared[1:-1].sum() + cfg.terminal_weight * squared[-1]
                     + cfg.reverse_weight * np.sum(reverse**2))  # fmt: skip

    def _clear_of_obstacles(self, pose: np.ndarray, inputs: np.ndarray) -> bool:
        """Whether the rollout keeps ``h >= 0`` against every set ellipse at every stage.

        A pursuit guess through an obstacle would start the solver on the wrong side of it.
        """
        count = self._n_obstacles
        if count == 0:
            return True
        states = self._rollout(pose, inputs)[1:]
        lookahead = self.config.lookahead
        points = states[:, :2] + lookahead * np.column_stack((np.cos(states[:, 2]),
                                                              np.sin(states[:, 2])))  # fmt: skip
        stages = self._ellipses[:count, 1:]  # (count, N, 5), stage k against point k
        offset = points[None] - stages[..., :2]
        angle = np.arctan2(offset[..., 1], offset[..., 0]) - stages[..., 4]
        radius = polar_radius(stages[..., 2], stages[..., 3], angle)
        h = np.hypot(offset[..., 0], offset[..., 1]) - radius - float(self._params[5]) - lookahead
        return bool(np.all(h >= 0.0))

    def _initial_guess(
        self,
        pose: np.ndarray,
        goal: np.ndarray | None,
        u_reference: np.ndarray,
        u_previous: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Shift the last solution one step and roll it out from the measured pose.

        With a goal, a pursuit rollout (turn toward the goal, then drive) replaces the shifted
        plan when its goal cost is lower: after a goal switch, or when the last plan has
        settled at rest facing away, the shifted plan sits in a local minimum the solver
        does not leave (measured: reversing toward a goal 6 m behind at 0.05 m/s).
        """
        n, sv, sr = self.config.horizon, self._stage_vars, self._stage_rows
        w0 = np.zeros(sv * n + STATE_SIZE)
        fresh = False
        if self._last_inputs is None:
            if goal is None:
                inputs = np.tile(self._cold_input(pose, goal, u_reference), (n, 1))
            else:
                inputs = self._pursuit_inputs(pose, goal)
        else:
            inputs = np.vstack((self._last_inputs[1:], self._last_inputs[-1:]))
            if goal is not None:
                pursuit = self._pursuit_inputs(pose, goal)
                if self._goal_cost(pose, goal, pursuit) < self._goal_cost(
                    pose, goal, inputs
                ) and self._clear_of_obstacles(pose, pursuit):
                    inputs, fresh = pursuit, True
        if self._warm is None or fresh:
            lam_x, lam_g = np.zeros_like(w0), np.zeros(sr * n)
        else:
            lam_x_old, lam_g_old = self._warm
            lam_x = np.concatenate((lam_x_old[sv:], lam_x_old[-sv:]))
            lam_g = np.concatenate((lam_g_old[sr:], lam_g_old[-sr:]))
        states = self._rollout(pose, inputs)
        view = w0[: sv * n].reshape(n, sv)
        view[:, :3], view[:, 3:5], view[:, 5:] = (
            states[:-1],
            np.vstack((u_previous, inputs[:-1])),
            inputs,
        )
        w0[sv * n : sv * n + 3], w0[sv * n + 3 :] = states[-1], inputs[-1]
        return w0, lam_x, lam_g

    def solve(
        self,
        pose: np.ndarray,
        goal: np.ndarray | None,
        u_reference: np.ndarray,
        obstacles: np.ndarray,
        clearance: float,
        u_previous: np.ndarray | None,
    ) -> MPCSolution:
        start = time.perf_counter()
        pose = _as_vector(pose, 3, "pose")
        u_prev = self._u_previous if u_previous is None else _as_vector(u_previous, 2, "u_previous")
        n_obs = self._set_obstacles(pose, obstacles, clearance)
        self._n_obstacles = n_obs
        p = self._params
        if goal is None:
            p[0:2], p[4] = pose[:2], 0.0
        else:
            goal = _as_vector(goal, 2, "goal")
            p[0:2], p[4] = goal, 1.0
        p[2:4] = u_reference
        p[5] = clearance
        self._lbg[self._barrier_rows[:, :n_obs]] = 0.0
        self._lbg[self._barrier_rows[:, n_obs:]] = -np.inf
        self._lbx[:STATE_SIZE] = self._ubx[:STATE_SIZE] = np.concatenate((pose, u_prev))
        w0, lam_x0, lam_g0 = self._initial_guess(pose, goal, u_reference, u_prev)
        lam_g0[self._barrier_rows[:, n_obs:]] = 0.0
        try:
            result = self._solver(
                x0=w0, p=p, lbx=self._lbx, ubx=self._ubx, lbg=self._lbg, ubg=self._ubg,
                lam_x0=lam_x0, lam_g0=lam_g0,
            )  # fmt: skip
            stats = self._solver.stats()
            success, status = bool(stats["success"]), str(stats["return_status"])
            iterations = int(stats.get("iter_count", 0))
        except RuntimeError as error:  # NaN in an evaluation, solver exception
            success, status, iterations, result = False, f"exception: {error}", 0, None
        if success:
            w = np.asarray(result["x"]).ravel()
            self._warm = (np.asarray(result["lam_x"]).ravel(), np.asarray(result["lam_g"]).ravel())
            stages = w[: self._stage_vars * self.config.horizon].reshape(self.config.horizon, -1)
            inputs = self._clip_inputs(stages[:, 5:])
            states = np.vstack((stages[:, :3], w[-STATE_SIZE:][None, :3]))
            self._plan, self._plan_age, fallback = inputs, 0, "none"
        else:
            logger.debug("MPC solve failed (%s); using the fallback", status)
            inputs, fallback = self._fallback_inputs()
            states = self._rollout(pose, inputs)
        self._u_previous, self._last_inputs = inputs[0].copy(), inputs
        return MPCSolution(
            u=inputs[0].copy(), success=success, status=status,
            solve_time=time.perf_counter() - start, states=states, inputs=inputs,
            iterations=iterations, fallback=fallback,
        )  # fmt: skip

    def _set_obstacles(self, pose: np.ndarray, obstacles: np.ndarray, clearance: float) -> int:
        n, m = self.config.horizon, self.max_obstacles
        obstacles = np.asarray(obstacles, dtype=np.float64)
        if obstacles.size == 0:
            obstacles = np.zeros((0, n + 1, ELLIPSE_SIZE))
        if obstacles.ndim != 3 or obstacles.shape[1:] != (n + 1, ELLIPSE_SIZE):
            raise ValueError(
                f"obstacles must have shape (n, {n + 1}, 5) [x, y, a, b, theta], "
                f"got {obstacles.shape}"
            )
        if len(obstacles) > m:
            raise ValueError(f"at most max_obstacles={m} obstacles, got {len(obstacles)}")
        if not np.all(np.isfinite(obstacles)) or np.any(obstacles[..., 2:4] <= 0):
            raise ValueError("obstacles must be finite with semi-axes a, b > 0")
        if not np.isfinite(clearance) or clearance < 0:
            raise ValueError(f"clearance must be finite and >= 0 [m], got {clearance}")
        count = len(obstacles)
        self._ellipses[:count] = obstacles
        parked = self._ellipses[count:]
        parked[...] = (pose[0] + _PARKING_OFFSET, pose[1], 1.0, 1.0, 0.0)
        return count

    def _clip_inputs(self, inputs: np.ndarray) -> np.ndarray:
        """Remove solver-tolerance excursions so the applied input is exactly in U."""
        clipped = np.clip(inputs, self.robot.u_low, self.robot.u_high)
        if not len(self._extra_b):
            return clipped
        return np.array([self.robot.scale_into_input_set(u) for u in clipped])

    def _fallback_inputs(self) -> tuple[np.ndarray, str]:
        """The last successful plan advanced by one more step, else braking (u = 0)."""
        n = self.config.horizon
        self._warm = None
        if self._plan is not None and self._plan_age + 1 < n:
            self._plan_age += 1
            tail = self._plan[self._plan_age :]
            inputs = np.vstack((tail, np.zeros((self._plan_age, 2))))
            return inputs, "shifted_plan"
        self._plan = None
        return np.zeros((n, 2)), "brake"


class SafeMPC:
    """MPC with discrete D-CBF constraints on predicted ellipses (the paper's backup u_bs).

    With a goal it minimizes the paper's goal-seeking cost; without one it is a predictive
    safety filter, minimizing ``sum_k ||u_k - u_reference||^2``. Either way every predicted
    step keeps ``h(x_{k+1}, E_{k+1}) >= (1 - gamma) h(x_k, E_k)`` for each given ellipse, so
    ``h >= 0`` along the plan whenever ``h >= 0`` now. The same instance serves ``mpc-all``
    with a larger ``max_obstacles``.

    Args:
        robot: input limits (``A u <= b``: box rows as bounds, extra rows as constraints).
        config: horizon, weights, solver; defaults to ``MPCConfig()``.
        max_obstacles: number of ellipse slots compiled into the solver (>= 0). Unused slots
            are parked 1 km away and their rows left unbounded, so they never bind.
    """

    def __init__(
        self, robot: RobotSpec, config: MPCConfig | None = None, max_obstacles: int = 10
    ) -> None:
        self.config = MPCConfig() if config is None else config
        self.robot = robot
        self._problem = _RecedingHorizonProblem(robot, self.config, max_obstacles)

    @property
    def max_obstacles(self) -> int:
        return self._problem.max_obstacles

    def solve(
        self,
        pose: np.ndarray,
        goal: np.ndarray | None,
        u_reference: np.ndarray,
        obstacles: np.ndarray,
        clearance: float,
        u_previous: np.ndarray | None = None,
    ) -> MPCSolution:
        """Solve once from ``pose``; never raises on solver failure (see ``MPCSolution``).

        Args:
            pose: ``(x [m], y [m], theta [rad])`` in the world frame.
            goal: ``(x, y)`` [m] in the world frame, or None for the filter cost.
            u_reference: physical ``(v, w)`` to stay close to in filter mode (ignored with a
                goal).
            obstacles: ``(n, N+1, 5)`` predicted ellipses ``[x_c, y_c, a, b, theta]``, row
                ``k`` at time ``k dt`` from now; ``n <= max_obstacles``.
            clearance: R_safe + robot radius [m] (>= 0); the look-ahead L is added inside.
            u_previous: input applied in the last period, for the rate cost; defaults to the
                ``u`` this instance returned last.
        """
        u_reference = _as_vector(u_reference, 2, "u_reference")
        return self._problem.solve(pose, goal, u_reference, obstacles, clearance, u_previous)

    def reset(self) -> None:
        """Forget the warm start (call at episode start)."""
        self._problem.reset()


class NominalMPC:
    """Goal-seeking MPC without obstacle constraints: the paper's nominal input u_nom.

    Args:
        robot: input limits.
        config: horizon, weights, solver; defaults to ``MPCConfig()``.
    """

    def __init__(self, robot: RobotSpec, config: MPCConfig | None = None) -> None:
        self.config = MPCConfig() if config is None else config
        self.robot = robot
        self._problem = _RecedingHorizonProblem(robot, self.config, 0)
        self._no_obstacles = np.zeros((0, self.config.horizon + 1, ELLIPSE_SIZE))

    def solve(
        self, pose: np.ndarray, goal: np.ndarray, u_previous: np.ndarray | None = None
    ) -> MPCSolution:
        """Plan from ``pose`` (x, y, theta) toward ``goal`` (x, y), both world frame [m, rad]."""
        if goal is None:
            raise ValueError("NominalMPC.solve needs a goal (x, y) [m]")
        return self._problem.solve(pose, goal, np.zeros(2), self._no_obstacles, 0.0, u_previous)

    def reset(self) -> None:
        """Forget the warm start (call at episode start)."""
        self._problem.reset()
