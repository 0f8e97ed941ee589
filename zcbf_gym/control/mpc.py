"""CasADi receding-horizon controllers: the nominal goal-seeking MPC and the D-CBF MPC.

:class:`SafeMPC` (the paper's backup ``u_bs``: discrete D-CBF rows on predicted ellipses) and
:class:`NominalMPC` (the paper's ``u_nom``, no obstacles) are thin wrappers around one
parametric problem. Where the parts live:

- :mod:`mpc_config`: :class:`MPCConfig`, :class:`MPCSolution`, block sizes.
- :mod:`mpc_model`: the CasADi model, D-CBF rows, costs and solver options (the
  formulation and the measured solver choice are documented there).
- :mod:`mpc_guess`: scalar rollouts and the pursuit start guess.
- :mod:`mpc_problem`: the solver, its buffers, warm start and fallback plan.
- :mod:`mpc_compile`: the NLP functions compiled to C, cached on disk (``MPCConfig.jit``).

The names defined there are re-exported here, where callers have always imported them.
"""

from __future__ import annotations

import numpy as np

from zcbf_gym.common.robot_spec import RobotSpec
from zcbf_gym.common.validation import as_vector
from zcbf_gym.control.barriers import Barrier
from zcbf_gym.control.mpc_config import (
    ELLIPSE_SIZE,
    INPUT_SIZE,
    SOLVERS,
    STATE_SIZE,
    MPCConfig,
    MPCSolution,
)
from zcbf_gym.control.mpc_model import ellipse_barrier, unicycle_transition
from zcbf_gym.control.mpc_problem import _RecedingHorizonProblem

__all__ = [
    "ELLIPSE_SIZE",
    "INPUT_SIZE",
    "SOLVERS",
    "STATE_SIZE",
    "MPCConfig",
    "MPCSolution",
    "NominalMPC",
    "SafeMPC",
    "ellipse_barrier",
    "unicycle_transition",
]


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
        barrier: the barrier ``h`` of the D-CBF rows: a registered name
            (``FilterConfig.distance_model``) or a :class:`~zcbf_gym.control.barriers.Barrier`;
            its CasADi form is compiled into the solver here, once.
    """

    def __init__(
        self,
        robot: RobotSpec,
        config: MPCConfig | None = None,
        max_obstacles: int = 10,
        barrier: str | Barrier = "radial",
    ) -> None:
        self.config = MPCConfig() if config is None else config
        self.robot = robot
        self._problem = _RecedingHorizonProblem(robot, self.config, max_obstacles, barrier)

    @property
    def max_obstacles(self) -> int:
        return self._problem.max_obstacles

    @property
    def compiled(self) -> bool:
        """Whether the solver evaluates the compiled NLP functions (``MPCConfig.jit``)."""
        return self._problem.compiled

    @property
    def barrier(self) -> Barrier:
        """The barrier of the D-CBF rows."""
        return self._problem.barrier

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
        u_reference = as_vector(u_reference, 2, "u_reference")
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
