"""Start guesses of the receding-horizon solver: scalar rollouts and the pursuit plan.

A good primal start decides whether the MPC leaves a local minimum (``mpc_problem`` picks
between the shifted last plan and the pursuit plan here). Everything runs in scalar ``math``
on Python floats: numpy on scalars cost ~7 us per step here, ``math`` ~1 us, and each call
rolls out up to three plans. The rollouts step with :func:`~zcbf_gym.common.unicycle_arc`,
the simulator's own exact kinematics.
"""

from __future__ import annotations

import math

import numpy as np

from zcbf_gym.common.robot_spec import RobotSpec, unicycle_arc
from zcbf_gym.control.barriers import Barrier
from zcbf_gym.control.mpc_config import MPCConfig


def rollout(pose: np.ndarray, inputs: np.ndarray, dt: float, backend: str = "numpy") -> np.ndarray:
    """Poses ``(N+1, 3)`` from ``pose`` under ``inputs`` ``(N, 2)``, steps of ``dt`` [s].

    ``backend="numba"``: the compiled :func:`zcbf_gym.control.kernels.unicycle_rollout`.
    """
    if backend == "numba":
        from zcbf_gym.control.kernels import unicycle_rollout

        return unicycle_rollout(np.asarray(pose, dtype=np.float64),
                                np.asarray(inputs, dtype=np.float64), float(dt))  # fmt: skip
    out = [(float(pose[0]), float(pose[1]), float(pose[2]))]
    x, y, theta = out[0]
    for v, w in inputs.tolist():
        x, y, theta = unicycle_arc(x, y, theta, v, w, dt)
        out.append((x, y, theta))
    return np.array(out)


def pursuit_inputs(
    robot: RobotSpec, config: MPCConfig, pose: np.ndarray, goal: np.ndarray
) -> np.ndarray:
    """Inputs ``(N, 2)`` of the pursuit law (:func:`pursuit_plan` without the poses)."""
    return pursuit_plan(robot, config, pose, goal)[0]


def pursuit_plan(
    robot: RobotSpec, config: MPCConfig, pose: np.ndarray, goal: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Inputs ``(N, 2)`` of a pursuit law (turn toward the goal and drive) and their rollout.

    The poses ``(N+1, 3)`` are those of :func:`rollout` (the same steps): the law
    integrates them anyway, and the caller needs them for the cost, the collision check and
    the start guess (one rollout instead of three).

    At rest with u = 0 the position cost has a zero gradient for a goal straight to the
    side or behind (moving or turning alone does not change the distance to first order),
    so a cold start from zeros can stall there; a pursuit-like guess breaks that symmetry.
    With a goal behind and reversing costly (``reverse_weight > 0``) the law turns on the
    spot: ``sin(bearing)`` would vanish for a goal straight behind, the same trap.
    The input box is applied per step, the extra input-set rows at the end.
    ``config.backend == "numba"`` runs the law compiled
    (:func:`zcbf_gym.control.kernels.pursuit_rollout`).
    """
    if config.backend == "numba":
        from zcbf_gym.control.kernels import pursuit_rollout

        inputs, poses = pursuit_rollout(
            np.asarray(pose, dtype=np.float64), np.asarray(goal, dtype=np.float64),
            config.horizon, config.dt, float(robot.u_low[0]), float(robot.v_max),
            float(robot.w_max), config.reverse_weight > 0.0,
        )  # fmt: skip
        if robot.extra_matrix:
            inputs = np.array([robot.scale_into_input_set(u) for u in inputs])
            return inputs, rollout(pose, inputs, config.dt, config.backend)
        return inputs, poses
    gx, gy = float(goal[0]), float(goal[1])
    x, y, theta = float(pose[0]), float(pose[1]), float(pose[2])
    v_low, v_high, w_max = float(robot.u_low[0]), robot.v_max, robot.w_max
    turn_only = config.reverse_weight > 0.0
    inputs, poses = [], [(x, y, theta)]
    for _ in range(config.horizon):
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
        x, y, theta = unicycle_arc(x, y, theta, v, w, config.dt)
        poses.append((x, y, theta))
    inputs = np.array(inputs)
    if robot.extra_matrix:
        inputs = np.array([robot.scale_into_input_set(u) for u in inputs])
        return inputs, rollout(pose, inputs, config.dt)
    return inputs, np.array(poses)


def goal_cost(
    config: MPCConfig, v_max: float, states: np.ndarray, goal: np.ndarray, inputs: np.ndarray
) -> float:
    """The goal-mode position, terminal and reverse costs of ``inputs`` and their rollout
    ``states`` ``(N+1, 3)`` (:func:`rollout`)."""
    cfg = config
    positions = states[:, :2]
    squared = np.sum((positions - goal) ** 2, axis=1)
    reverse = np.minimum(inputs[:, 0] / v_max, 0.0)
    return float(cfg.position_weight * squared[1:-1].sum() + cfg.terminal_weight * squared[-1]
                 + cfg.reverse_weight * np.sum(reverse**2))  # fmt: skip


def clear_of_obstacles(
    states: np.ndarray, ellipses: np.ndarray, clearance: float, lookahead: float, barrier: Barrier
) -> bool:
    """Whether rolled-out ``states`` ``(N, 3)`` (k = 1..N) keep ``h >= 0`` at every stage.

    A pursuit guess through an obstacle would start the solver on the wrong side of it.

    Args:
        states: poses k = 1..N of the rollout.
        ellipses: ``(count, N, 5)`` ellipses at k = 1..N, stage k against pose k.
        clearance: R_safe + robot radius [m]; the look-ahead is added here.
        lookahead: L [m].
        barrier: the MPC's barrier (its numpy form).
    """
    points = states[:, :2] + lookahead * np.column_stack((np.cos(states[:, 2]),
                                                          np.sin(states[:, 2])))  # fmt: skip
    h = barrier.values_at(points[None], ellipses, clearance) - lookahead
    return bool(np.all(h >= 0.0))
