"""The paper's NMPC-CBF baseline: an NMPC and a CBF-QP on a barrier learned online from LiDAR.

Keyumarsi et al. (RA-L 2023) synthesize a CBF online from LiDAR data and use it in an NMPC.
The learner (:class:`~zcbf_gym.control.learned_barrier.LearnedBarrier`: scan samples, replay
memory, random Fourier features trained by SGD) and :class:`LearnedCBFConfig` live in
:mod:`learned_barrier` (re-exported here); this module holds the controller:

- Controller (``controller="nmpc"``, the default, as in the original): a goal-seeking NMPC
  (CasADi + IPOPT, multiple shooting, the exact arc model of the plant) with the discrete
  D-CBF ``h(x_{k+1}) >= (1 - decay) h(x_k)`` on the learned barrier, whose analytic form
  (the fixed features with the current weights as parameters) is compiled into the solver
  once. When it fails, or with ``controller="qp"``, the minimally invasive CBF-QP
  ``min ||u - u_nom||^2`` s.t. ``A u <= b``, ``dh/dz dz/du u >= -gamma h`` (one row, OSQP via
  :class:`~zcbf_gym.control.safety_qp.SafetyQP` with its LP/braking fallback) acts. The QP
  alone deadlocks in front of an obstacle straight ahead (one step cannot plan around it).

Differences from the original: a linear model on random features trained by SGD instead of
their learner; a shorter horizon; static-world labels (a moving obstacle's old samples linger
in the memory until overwritten, and ``h`` has no obstacle-motion term). Like the original
it needs no clustering or tracking, and it shares the weakness the paper reports: the
barrier lags behind what the scan shows.
"""

from __future__ import annotations

import hashlib
import time as _time

import casadi as ca
import numpy as np

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.common.robot_spec import RobotSpec
from zcbf_gym.common.validation import check_instance
from zcbf_gym.control.barriers import lookahead_point
from zcbf_gym.control.filter_diagnostics import (
    STATUS_NMPC_FAILED,
    FilterDiagnostics,
    nmpc_failed_status,
)
from zcbf_gym.control.learned_barrier import CONTROLLERS, LearnedBarrier, LearnedCBFConfig
from zcbf_gym.control.mpc_model import unicycle_transition
from zcbf_gym.control.safety_qp import STATUS_OK, SafetyQP, project_to_input_set

__all__ = [
    "CONTROLLERS",
    "LearnedBarrier",
    "LearnedBarrierMPC",
    "LearnedCBFConfig",
    "LearnedCBFFilter",
]


_NMPC_SOLVERS: dict[tuple, ca.Function] = {}


def _compiled_nmpc(
    config: LearnedCBFConfig,
    robot_key: tuple[float, float, float],
    features_key: tuple[str, float],
    weights: np.ndarray,
    offsets: np.ndarray,
) -> ca.Function:
    """The NMPC's IPOPT solver, built once per process for each ``(config, robot, features)``.

    Building took ~0.6 s, paid once per episode before. The features are part of the key
    (``features_key`` is their digest and scale). IPOPT's ``nlpsol`` keeps no state between
    calls that changes its output (a test interleaves two controllers on one solver and
    compares with a fresh one bit for bit; FATROP does keep state, see
    :func:`~zcbf_gym.control.mpc_problem._nlp_graph`), so controllers with equal keys share
    it; calls must not overlap in time (each reads ``stats()`` right after its own call).
    """
    key = (config, robot_key, features_key)
    if key not in _NMPC_SOLVERS:
        if len(_NMPC_SOLVERS) >= 16:  # a sweep over configs must not hold every solver
            _NMPC_SOLVERS.clear()
        _NMPC_SOLVERS[key] = _build_nmpc(config, robot_key, features_key[1], weights, offsets)
    return _NMPC_SOLVERS[key]


def _build_nmpc(
    config: LearnedCBFConfig,
    robot_key: tuple[float, float, float],
    scale: float,
    weights: np.ndarray,
    offsets: np.ndarray,
) -> ca.Function:
    radius, v_max, w_max = robot_key
    n, d = config.horizon, config.n_features
    x_init, goal, u_prev = ca.SX.sym("x_init", 3), ca.SX.sym("goal", 2), ca.SX.sym("u_prev", 2)
    coef, intercept = ca.SX.sym("coef", d), ca.SX.sym("intercept")
    clearance = config.lookahead_clearance(radius)
    W, c = ca.DM(weights), ca.DM(offsets)

    def h(state: ca.SX) -> ca.SX:
        z = ca.vertcat(state[0] + config.lookahead * ca.cos(state[2]),
                       state[1] + config.lookahead * ca.sin(state[2]))  # fmt: skip
        return scale * ca.dot(coef, ca.cos(ca.mtimes(W.T, z) + c)) + intercept - clearance

    states = [ca.SX.sym(f"x{k}", 3) for k in range(n + 1)]
    inputs = [ca.SX.sym(f"u{k}", 2) for k in range(n)]
    u_scale = ca.DM([v_max, w_max])
    rows, cost, previous = [states[0] - x_init], 0.0, u_prev
    for k in range(n):
        x_next = unicycle_transition(ca.vertcat(states[k], 0, 0), inputs[k], config.dt)[:3]
        rows.append(states[k + 1] - x_next)
        rows.append(h(states[k + 1]) - (1.0 - config.dcbf_decay) * h(states[k]))
        cost += config.input_rate_weight * ca.sumsqr((inputs[k] - previous) / u_scale)
        cost += config.position_weight * ca.sumsqr(states[k + 1][:2] - goal)
        previous = inputs[k]
    cost += config.terminal_weight * ca.sumsqr(states[n][:2] - goal)
    nlp = {
        "x": ca.vertcat(*states, *inputs),
        "p": ca.vertcat(x_init, goal, u_prev, coef, intercept),
        "f": cost,
        "g": ca.vertcat(*rows),
    }
    options = {
        "expand": True,
        "print_time": False,
        "error_on_fail": False,
        "ipopt": {"print_level": 0, "sb": "yes", "max_iter": config.max_iterations,
                  "tol": 1e-6, "acceptable_tol": 1e-4, "mu_init": 1e-2},
    }  # fmt: skip
    return ca.nlpsol("learned_cbf_nmpc", "ipopt", nlp, options)


class LearnedBarrierMPC:
    """Goal-seeking NMPC with the discrete D-CBF on the learned barrier (CasADi + IPOPT).

    Decision variables ``[x_0..x_N, u_0..u_{N-1}]`` (multiple shooting, 3-state unicycle);
    parameters ``[x_init (3), goal (2), u_prev (2), coef (D), intercept]``. The features are
    fixed per learner, so the solver is built once per process and structure
    (:func:`_compiled_nmpc`); each step only changes parameters.

    Args:
        robot: input box (variable bounds) and radius.
        config: horizon, weights, barrier look-ahead and clearance.
        barrier: the learner whose features are compiled in.
    """

    def __init__(self, robot: RobotSpec, config: LearnedCBFConfig, barrier: LearnedBarrier) -> None:
        self.robot, self.config = robot, config
        n = config.horizon
        weights, offsets, scale = barrier.features
        features_key = hashlib.sha1(np.concatenate((weights.ravel(), offsets)).tobytes())
        self._solver = _compiled_nmpc(
            config,
            (float(robot.radius), float(robot.v_max), float(robot.w_max)),
            (features_key.hexdigest(), float(scale)),
            weights,
            offsets,
        )
        n_x, n_u = 3 * (n + 1), 2 * n
        self._lbx, self._ubx = np.full(n_x + n_u, -np.inf), np.full(n_x + n_u, np.inf)
        self._lbx[n_x:], self._ubx[n_x:] = np.tile(robot.u_low, n), np.tile(robot.u_high, n)
        self._lbg, self._ubg = np.zeros(3 + 4 * n), np.zeros(3 + 4 * n)
        barrier_rows = 3 + 4 * np.arange(n) + 3
        self._ubg[barrier_rows] = np.inf
        self._n_x = n_x
        self._guess: np.ndarray | None = None

    def reset(self) -> None:
        self._guess = None

    def solve(
        self, pose: np.ndarray, goal: np.ndarray, u_prev: np.ndarray, barrier: LearnedBarrier
    ) -> tuple[np.ndarray, bool]:
        """First input of the plan ``(v, w)`` and whether IPOPT converged."""
        coef, intercept = barrier.parameters
        params = np.concatenate((pose, goal, u_prev, coef, [intercept]))
        n = self.config.horizon
        if self._guess is None:
            guess = np.concatenate((np.tile(pose, n + 1), np.zeros(2 * n)))
        else:  # shift the last plan one step
            states = self._guess[: self._n_x].reshape(n + 1, 3)
            inputs = self._guess[self._n_x :].reshape(n, 2)
            states = np.vstack((pose, states[2:], states[-1:]))
            guess = np.concatenate((states.ravel(), inputs[1:].ravel(), inputs[-1]))
        try:
            result = self._solver(x0=guess, p=params, lbx=self._lbx, ubx=self._ubx,
                                  lbg=self._lbg, ubg=self._ubg)  # fmt: skip
        except RuntimeError:  # NaN in an evaluation: the caller falls back to the QP
            self._guess = None
            return np.zeros(2), False
        ok = bool(self._solver.stats()["success"])
        solution = np.asarray(result["x"]).ravel()
        if not ok or not np.all(np.isfinite(solution)):
            self._guess = None
            return np.zeros(2), False
        self._guess = solution
        u = solution[self._n_x : self._n_x + 2]
        return np.clip(u, self.robot.u_low, self.robot.u_high), True


class LearnedCBFFilter:
    """The NMPC-CBF baseline as a safety filter: learn the barrier from the scan, then act.

    It has the protocol of :class:`~zcbf_gym.control.filter.SafetyFilter` (``filter``,
    ``reset``, ``robot``, ``config``, ``method``), so
    ``SafetyFilterWrapper(env, safety_filter=LearnedCBFFilter(robot))`` runs it in the env
    with the same ``info`` keys as the paper's filters. Its
    :class:`~zcbf_gym.control.filter_diagnostics.FilterDiagnostics` read: ``mode``
    ``"backup"`` when the learned-barrier NMPC acted, ``"exploration"`` when the CBF-QP
    changed ``u_nom`` and ``"goal-seeking"`` when it did not (``rho`` 1 then, else 0);
    ``status`` ``"backup-failed-fallback"`` (or ``"backup-failed+<qp status>"``) when the
    NMPC failed and the QP replaced it; one barrier (``n_tracks = n_active = 1``, ``h`` its
    value [m]) and no perception (``perception = None``); ``solve_time`` and
    ``total_time`` both count learning + NMPC/QP [s].

    Args:
        robot: footprint radius and input set.
        config: parameters; ``LearnedCBFConfig()`` when ``None``.
    """

    #: The evaluation method this filter is (``FilterDiagnostics.method``).
    method = "nmpc-cbf"

    def __init__(self, robot: RobotSpec, config: LearnedCBFConfig | None = None) -> None:
        check_instance("LearnedCBFFilter", "robot", robot, RobotSpec)
        check_instance("LearnedCBFFilter", "config", config, LearnedCBFConfig, allow_none=True)
        self.robot = robot
        self.config = LearnedCBFConfig() if config is None else config
        self.barrier = LearnedBarrier(self.config)
        self._A, self._b = robot.input_set
        self._qp = SafetyQP(self._A, self._b, 1)
        self._clearance = self.config.lookahead_clearance(robot.radius)
        self._mpc = (
            LearnedBarrierMPC(robot, self.config, self.barrier)
            if self.config.controller == "nmpc"
            else None
        )
        self._u_prev = np.zeros(2)

    def reset(self) -> None:
        self.barrier.reset()
        if self._mpc is not None:
            self._mpc.reset()
        self._u_prev = np.zeros(2)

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
        """Learn from ``scan`` at ``pose`` (world frame), then return the safe input.

        With the NMPC and a ``goal`` (world ``(x, y)`` [m]) the NMPC plans toward it
        (``u_nom`` is then unused unless the NMPC fails); otherwise ``u_nom`` is filtered
        by the CBF-QP. Never raises on solver failure: the QP fallback (then braking) acts.
        ``time`` and ``scan_time`` [s] are part of the filter protocol; the learner takes
        every scan as current (the original has no stale-scan handling), so it reads
        neither.

        Returns:
            ``(u_safe, diagnostics)``: the input ``(v, w)`` and what this step did.
        """
        start = _time.perf_counter()
        self.barrier.update(scan, pose)
        u_nom = project_to_input_set(
            np.clip(np.asarray(u_nom, dtype=np.float64), self.robot.u_low, self.robot.u_high),
            self._A,
            self._b,
        )
        z, jacobian = lookahead_point(pose, self.config.lookahead)
        value, gradient = self.barrier.value_and_gradient(z)
        h = float(value - self._clearance)
        u, status = None, STATUS_OK
        if self._mpc is not None and goal is not None:
            u_mpc, ok = self._mpc.solve(np.asarray(pose, dtype=np.float64),
                                        np.asarray(goal, dtype=np.float64), self._u_prev,
                                        self.barrier)  # fmt: skip
            if ok:
                u = u_mpc
            else:
                status = STATUS_NMPC_FAILED
        nmpc_acted = u is not None
        if u is None:
            lg = (gradient @ jacobian)[None, :]
            result = self._qp.solve(u_nom, lg, np.array([-self.config.gamma * h]))
            u = result.u
            status = nmpc_failed_status(result.status) if status != STATUS_OK else result.status
        u = project_to_input_set(u, self._A, self._b)
        self._u_prev = u.copy()
        return u, self._diagnostics(u_nom, u, h, status, nmpc_acted, start)

    def _diagnostics(
        self,
        u_nom: np.ndarray,
        u: np.ndarray,
        h: float,
        status: str,
        nmpc_acted: bool,
        start: float,
    ) -> FilterDiagnostics:
        """The step in the filter's terms (the class docstring says how they map)."""
        elapsed = _time.perf_counter() - start
        intervened = bool(np.linalg.norm(u - u_nom) > 1e-9)
        mode = "backup" if nmpc_acted else "exploration" if intervened else "goal-seeking"
        return FilterDiagnostics(
            mode=mode,
            method=self.method,
            status=status,
            n_tracks=1,
            n_active=1,
            n_dropped=0,
            intervened=intervened,
            u_nominal=u_nom,
            u_safe=u.copy(),
            h_min=h,
            rho=1.0 if mode == "goal-seeking" else 0.0,
            solve_time=elapsed,
            total_time=elapsed,
            h=np.array([h]),
            active=np.ones(1, dtype=bool),
            perception=None,
        )
