"""The backup MPC's D-CBF rows as its NLP states them, and as a barrier's numpy form gives them.

For the tests that check a barrier's CasADi form inside the MPC against its numpy form.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from zcbf_gym.control.barriers import lookahead_point
from zcbf_gym.control.mpc import INPUT_SIZE, STATE_SIZE, MPCSolution, SafeMPC
from zcbf_gym.control.mpc_model import build_nlp


def nlp_dcbf_rows(
    mpc: SafeMPC, solution: MPCSolution, obstacles: np.ndarray, clearance: float
) -> np.ndarray:
    """``(n_obstacles, N)`` D-CBF rows of ``mpc``'s NLP (built as the MPC builds it, from its
    barrier's CasADi form) evaluated at ``solution``'s plan."""
    config, robot, slots = mpc.config, mpc.robot, mpc.max_obstacles
    A, _ = robot.input_set
    nlp = build_nlp(config, (robot.v_max, robot.w_max), A[4:], slots, mpc.barrier)
    rows = ca.Function("g", [nlp["x"], nlp["p"]], [nlp["g"]])
    n = config.horizon
    previous = np.vstack((np.zeros((1, 2)), solution.inputs))
    stages = [
        np.concatenate((solution.states[k], previous[k], solution.inputs[k])) for k in range(n)
    ]
    x = np.concatenate((*stages, solution.states[n], previous[n]))
    assert x.size == n * (STATE_SIZE + INPUT_SIZE) + STATE_SIZE
    ellipses = np.zeros((slots, n + 1, 5))
    ellipses[:] = (1e3, 0.0, 1.0, 1.0, 0.0)
    ellipses[: len(obstacles)] = obstacles
    p = np.concatenate(([0.0, 0.0, 0.0, 0.0, 1.0, clearance], ellipses.ravel()))
    g = np.asarray(rows(x, p)).reshape(n, -1)
    return g[:, g.shape[1] - slots :][:, : len(obstacles)].T


def numpy_dcbf_rows(
    mpc: SafeMPC, solution: MPCSolution, obstacles: np.ndarray, clearance: float
) -> np.ndarray:
    """The same rows from ``mpc.barrier``'s numpy form on the plan's look-ahead points."""
    config = mpc.config
    points = np.array([lookahead_point(s, config.lookahead)[0] for s in solution.states])
    h = mpc.barrier.values_at(points[None], obstacles, clearance + config.lookahead)
    return h[:, 1:] - (1.0 - config.dcbf_decay) * h[:, :-1]
