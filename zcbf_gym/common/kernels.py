"""Compiled kinematics shared by the env and the control kernels."""

from __future__ import annotations

import math

from zcbf_gym.common.jit import kernel


@kernel
def unicycle_arc_kernel(
    x: float, y: float, theta: float, v: float, w: float, dt: float
) -> tuple[float, float, float]:
    """:func:`zcbf_gym.common.robot_spec.unicycle_arc`, the same operations compiled (for
    the contact samples inside a physics substep and the MPC start-guess rollouts)."""
    dtheta = w * dt
    if abs(dtheta) < 1e-9:
        forward = v * dt * (1.0 - dtheta * dtheta / 6.0)
        lateral = v * dt * (dtheta / 2.0)
    else:
        forward = v / w * math.sin(dtheta)
        lateral = v / w * 2.0 * math.sin(0.5 * dtheta) ** 2
    c, s = math.cos(theta), math.sin(theta)
    return x + forward * c - lateral * s, y + forward * s + lateral * c, theta + dtheta
