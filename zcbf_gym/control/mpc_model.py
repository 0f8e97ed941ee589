"""The CasADi NLP of the receding-horizon controllers: model, D-CBF rows, costs, solver options.

Both controllers of :mod:`mpc` solve the paper's problem (eq. mpc) for the unicycle with the
exact arc discretization of :func:`zcbf_gym.common.unicycle_step`, so the prediction matches
the simulator's plant.
:class:`SafeMPC` adds the discrete D-CBF of docs/method.md section 3 on each predicted ellipse,

    h(x_{k+1}, E_{k+1}) >= (1 - gamma) h(x_k, E_k),   k = 0..N-1,

with h the configured barrier's CasADi form on the look-ahead point (:func:`ellipse_barrier`;
by default the paper's corrected Z-CBF-MBE barrier, see :mod:`barriers`).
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

The NLP functions compiled to C (:mod:`mpc_compile`, built once per machine, the same
numbers bit for bit) cut that evaluation ~7x: at 8 slots and 4 iterations the Hessian took
0.26 instead of 3.2 ms per solve and the whole warm solve 2.4 instead of 6.2 ms CPU. Of such
a solve FATROP took ~1.1 ms (0.56 of it in the compiled functions), CasADi's call around it
~0.3 ms and the Python around that (start guess, checks, ``stats()``) the rest.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from zcbf_gym.control.barriers import Barrier, resolve_barrier
from zcbf_gym.control.mpc_config import ELLIPSE_SIZE, INPUT_SIZE, STATE_SIZE, MPCConfig

_SINC_SMALL_SQ = 1e-8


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


def ellipse_barrier(
    pose: ca.SX,
    ellipse: ca.SX,
    clearance: ca.SX,
    lookahead: float,
    barrier: str | Barrier = "radial",
) -> ca.SX:
    """``h(z, E) - L`` on the look-ahead point ``z`` (symbolic): the D-CBF rows' barrier.

    ``barrier``'s CasADi form (:class:`~zcbf_gym.control.barriers.Barrier`, by default the
    paper's radial one) of ``z = (x + L cos th, y + L sin th)``; the look-ahead ``L`` is
    subtracted after it, which is ``h`` with the clearance grown by ``L`` (a barrier is a
    distance minus its clearance), so the disc of radius ``r + L`` around ``z`` covers the body.

    Args:
        pose: ``(x, y, theta, ...)``; only the first three entries are used.
        ellipse: ``(x_c, y_c, a, b, theta_ob)``.
        clearance: R_safe + robot radius [m].
        lookahead: L [m].
        barrier: a registered barrier's name or a ``Barrier``.
    """
    point = ca.vertcat(pose[0] + lookahead * ca.cos(pose[2]), pose[1] + lookahead * ca.sin(pose[2]))
    return resolve_barrier(barrier).casadi(point, ellipse, clearance) - lookahead


def build_nlp(
    config: MPCConfig,
    input_scale: tuple[float, float],
    extra_A: np.ndarray,
    max_obstacles: int,
    barrier: str | Barrier = "radial",
) -> dict[str, ca.SX]:
    """The parametric NLP ``{x, f, g, p}`` in FATROP's stage order (module docstring).

    Parameters ``p = [goal (2), u_ref (2), goal_on (1), clearance (1), ellipses (M, N+1, 5)]``.

    Args:
        config: horizon, step, weights, D-CBF decay and look-ahead.
        input_scale: ``(v_max, w_max)`` that normalize the inputs in the costs.
        extra_A: the input-set rows beyond the box, ``(k, 2)`` (``A u <= b`` rows per stage).
        max_obstacles: ellipse slots M (one D-CBF row each per stage).
        barrier: the D-CBF rows' barrier (its CasADi form), a registered name or a ``Barrier``.
    """
    cfg, n, m, form = config, config.horizon, max_obstacles, resolve_barrier(barrier)
    scale = ca.DM(list(input_scale))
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
        if len(extra_A):
            rows.append(ca.mtimes(ca.DM(extra_A), u))
        rows += [
            ellipse_barrier(x_next, ellipse(i, k + 1), clearance, cfg.lookahead, form)
            - (1.0 - cfg.dcbf_decay)
            * ellipse_barrier(x, ellipse(i, k), clearance, cfg.lookahead, form)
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


def solver_options(config: MPCConfig, stage_rows: int) -> tuple[str, dict]:
    """The ``nlpsol`` plugin name and its options; ``stage_rows`` rows per stage in ``g``."""
    cfg, n = config, config.horizon
    # No CasADi "jit": it compiles per instance; mpc_compile builds once per machine.
    common: dict = {"expand": True, "print_time": False, "error_on_fail": False}
    if cfg.solver == "fatrop":
        ng = stage_rows - STATE_SIZE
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
