"""The backup MPC's D-CBF rows as its NLP states them, and as a barrier's numpy form gives them.

For the tests that check a barrier's CasADi form inside the MPC against its numpy form.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from zcbf_gym.common import unicycle_step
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
    """The same rows from ``mpc.barrier``'s numpy form on the plan's look-ahead points.

    As in the NLP, row ``k`` takes ``x_{k+1} = F(x_k, u_k)`` (the arc step), not the plan's
    next state, which meets the dynamics only to the solver's tolerance.
    """
    config, states, inputs = mpc.config, solution.states, solution.inputs
    stepped = [unicycle_step(s, *u, config.dt) for s, u in zip(states[:-1], inputs, strict=True)]
    now = np.array([lookahead_point(s, config.lookahead)[0] for s in states[:-1]])
    after = np.array([lookahead_point(s, config.lookahead)[0] for s in stepped])
    grown = clearance + config.lookahead
    h_now = mpc.barrier.values_at(now[None], obstacles[:, :-1], grown)
    h_next = mpc.barrier.values_at(after[None], obstacles[:, 1:], grown)
    return h_next - (1.0 - config.dcbf_decay) * h_now
