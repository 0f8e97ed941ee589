"""The parametric receding-horizon problem behind :class:`~zcbf_gym.control.mpc.SafeMPC` and
:class:`~zcbf_gym.control.mpc.NominalMPC`: solver, buffers, warm start, fallback plan.

The NLP comes from :mod:`mpc_model` (its graph built once per process and problem structure)
and its solver once per instance, evaluating the NLP functions compiled to C when
:mod:`mpc_compile`'s cache holds them (the same numbers, ~2.5x faster); each call only writes
parameters, bounds and the start guess (:mod:`mpc_guess`) into preallocated buffers.
"""

from __future__ import annotations

import functools
import logging
import time

import casadi as ca
import numpy as np

from zcbf_gym.common.robot_spec import RobotSpec
from zcbf_gym.common.validation import as_vector, check_int, check_real
from zcbf_gym.control.barriers import Barrier, resolve_barrier
from zcbf_gym.control.mpc_compile import build_compiled, load_compiled, problem_key
from zcbf_gym.control.mpc_config import (
    ELLIPSE_SIZE,
    INPUT_SIZE,
    STATE_SIZE,
    MPCConfig,
    MPCSolution,
)
from zcbf_gym.control.mpc_guess import clear_of_obstacles, goal_cost, pursuit_plan, rollout
from zcbf_gym.control.mpc_model import build_nlp, solver_options

logger = logging.getLogger(__name__)

# Unused obstacle slots are parked this far from the robot (their rows are also unbounded).
_PARKING_OFFSET = 1.0e3


@functools.lru_cache(maxsize=32)
def _nlp_graph(
    config: MPCConfig,
    scale: tuple[float, float],
    extra_rows: tuple[tuple[float, ...], ...],
    max_obstacles: int,
    barrier: Barrier,
) -> dict[str, ca.SX]:
    """The symbolic NLP of one problem structure (``barrier`` included), built once per process.

    Building the graph took ~0.3 s and was paid by every new env and policy, i.e. by every
    evaluated episode. Only the graph is shared: each instance compiles its own solver from
    it, because a FATROP ``nlpsol`` keeps state between calls (measured: a solve after
    another problem's solve took 17 iterations instead of 15 and differed by 3e-5), so
    instances sharing one would change each other's results.
    """
    extra_A = np.array(extra_rows, dtype=np.float64).reshape(len(extra_rows), INPUT_SIZE)
    return build_nlp(config, scale, extra_A, max_obstacles, barrier)


@functools.lru_cache(maxsize=32)
def _problem_key(
    config: MPCConfig,
    scale: tuple[float, float],
    extra_rows: tuple[tuple[float, ...], ...],
    max_obstacles: int,
    barrier: Barrier,
) -> str:
    """The compiled functions' cache key of one problem structure (hashing its graph)."""
    nlp = _nlp_graph(config, scale, extra_rows, max_obstacles, barrier)
    name, options = solver_options(config, STATE_SIZE + len(extra_rows) + max_obstacles)
    return problem_key(nlp, name, options)


class _RecedingHorizonProblem:
    """The parametric NLP, its solver, the warm start and the fallback plan (shared code).

    Parameters ``p = [goal (2), u_ref (2), goal_on (1), clearance (1), ellipses (M, N+1, 5)]``;
    the initial state ``(pose, u_prev)`` is imposed through equal bounds on ``x_0``.
    ``barrier`` (a registered name or a :class:`~zcbf_gym.control.barriers.Barrier`) gives
    the D-CBF rows (its CasADi form) and the start guess's clearance test (its numpy form).
    """

    def __init__(
        self,
        robot: RobotSpec,
        config: MPCConfig,
        max_obstacles: int,
        barrier: str | Barrier = "radial",
    ) -> None:
        max_obstacles = check_int("", "max_obstacles", max_obstacles, low=0)
        self.robot, self.config, self.max_obstacles = robot, config, max_obstacles
        self.barrier = resolve_barrier(barrier)
        A, b = robot.input_set
        self._extra_A, self._extra_b = A[4:], b[4:]  # the box rows become variable bounds
        n, m = config.horizon, self.max_obstacles
        self._stage_vars = STATE_SIZE + INPUT_SIZE
        self._stage_rows = STATE_SIZE + len(self._extra_b) + m
        #: Whether the solver evaluates the compiled NLP functions (:mod:`mpc_compile`), and
        #: their name in its cache.
        self.compiled: bool
        self.cache_key: str
        self._solver, self.compiled = self._build_solver()
        self._allocate_buffers()
        self.reset()
        self._load_guess_kernels()
        logger.debug("built %s MPC: N=%d, %d obstacle slots", config.solver, n, m)

    # ---- construction -------------------------------------------------------------------
    def _build_solver(self) -> tuple[ca.Function, bool]:
        """``(the nlpsol, whether it evaluates compiled NLP functions)``: compiled when the
        cache has them (or ``config.jit`` and the build succeeded).

        The compiled functions give the interpreted ones' numbers bit for bit
        (:mod:`mpc_compile`).
        """
        scale = (float(self.robot.v_max), float(self.robot.w_max))
        extra_rows = tuple(map(tuple, np.asarray(self._extra_A, dtype=np.float64).tolist()))
        nlp = _nlp_graph(self.config, scale, extra_rows, self.max_obstacles, self.barrier)
        name, options = solver_options(self.config, self._stage_rows)
        key = _problem_key(self.config, scale, extra_rows, self.max_obstacles, self.barrier)
        self.cache_key = key
        functions = load_compiled(key)
        if functions is None:
            solver = ca.nlpsol(f"mpc_{name}", name, nlp, options)
            functions = build_compiled(key, solver) if self.config.jit else None
            if functions is None:
                return solver, False
        return ca.nlpsol(f"mpc_{name}", name, nlp, options | {"cache": functions}), True

    def _load_guess_kernels(self) -> None:
        """Call the start guess's compiled kernels once, so that loading them (~5 ms from
        numba's cache on the first call in a process, more on the first import) happens
        here and not in the first solve of the control loop. Pure functions: no state."""
        if self.config.backend != "numba":
            return
        pose, inputs = np.zeros(3), np.zeros((self.config.horizon, INPUT_SIZE))
        self._rollout(pose, inputs)
        pursuit_plan(self.robot, self.config, pose, np.ones(2))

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
        """Poses ``(N+1, 3)`` under ``inputs`` (:func:`mpc_guess.rollout`)."""
        return rollout(pose, inputs, self.config.dt, self.config.backend)

    def _clear_of_obstacles(self, states: np.ndarray) -> bool:
        """Whether the rollout ``states`` keep ``h >= 0`` against every set ellipse."""
        count = self._n_obstacles
        if count == 0:
            return True
        return clear_of_obstacles(states[1:], self._ellipses[:count, 1:], float(self._params[5]),
                                  self.config.lookahead, self.barrier)  # fmt: skip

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
                u_cold = np.clip(u_reference, self.robot.u_low, self.robot.u_high)
                inputs = np.tile(u_cold, (n, 1))
                states = self._rollout(pose, inputs)
            else:
                inputs, states = pursuit_plan(self.robot, self.config, pose, goal)
        else:
            inputs = np.vstack((self._last_inputs[1:], self._last_inputs[-1:]))
            states = self._rollout(pose, inputs)
            if goal is not None:
                pursuit, pursued = pursuit_plan(self.robot, self.config, pose, goal)
                v_max = self.robot.v_max
                if goal_cost(self.config, v_max, pursued, goal, pursuit) < goal_cost(
                    self.config, v_max, states, goal, inputs
                ) and self._clear_of_obstacles(pursued):
                    inputs, states, fresh = pursuit, pursued, True
        if self._warm is None or fresh:
            lam_x, lam_g = np.zeros_like(w0), np.zeros(sr * n)
        else:
            lam_x_old, lam_g_old = self._warm
            lam_x = np.concatenate((lam_x_old[sv:], lam_x_old[-sv:]))
            lam_g = np.concatenate((lam_g_old[sr:], lam_g_old[-sr:]))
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
        pose = as_vector(pose, 3, "pose")
        u_prev = self._u_previous if u_previous is None else as_vector(u_previous, 2, "u_previous")
        n_obs = self._set_obstacles(pose, obstacles, clearance)
        self._n_obstacles = n_obs
        p = self._params
        if goal is None:
            p[0:2], p[4] = pose[:2], 0.0
        else:
            goal = as_vector(goal, 2, "goal")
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
            capped=not success and iterations >= self.config.max_iterations,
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
        check_real("", "clearance", clearance, low=0.0)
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
