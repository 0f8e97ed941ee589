"""A barrier plugin, written only against the public registry: ``"scaled-radial"``.

The paper's radial barrier of the ellipse scaled by :data:`SCALE` about its centre,

    h = ||p - c|| - SCALE * l(Theta) - clearance = ||p - c|| (1 - SCALE / rho) - clearance,

with ``rho = sqrt((e_x / a)^2 + (e_y / b)^2)`` the ellipse norm of ``p - c`` in the ellipse
frame ``(e_x, e_y)`` (``l(Theta) = ||p - c|| / rho``). It keeps the robot ``(SCALE - 1)
l(Theta)`` farther out than the radial barrier does: a cautious model for obstacles whose
ellipse fit under-covers them. Importing this module registers it.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from zcbf_gym.control.barriers import Barrier, BarrierValues, register_barrier

NAME = "scaled-radial"
SCALE = 1.25
_CENTRE = 1e-12  # [m]: below this the direction centre -> point is undefined
_GUARD_SQ = 1e-12  # [m^2]: keeps the CasADi roots differentiable at the centre


def scaled_radial_barrier(
    point: np.ndarray, ellipses: np.ndarray, clearance: float
) -> BarrierValues:
    """numpy form: ``h``, ``dh/dp`` and ``dh/d[x_c, y_c, a, b, theta]`` per ellipse row.

    At the centre (undefined direction) the minor axis is taken, as the built-ins do:
    ``h = -SCALE b - clearance``, gradient the unit minor-axis vector.
    """
    xc, yc, a, b, th = np.asarray(ellipses, dtype=np.float64).reshape(-1, 5).T
    point = np.asarray(point, dtype=np.float64)
    dx, dy = point[..., 0] - xc, point[..., 1] - yc
    c, s = np.cos(th), np.sin(th)
    ex, ey = c * dx + s * dy, -s * dx + c * dy
    dist = np.hypot(dx, dy)
    centre = dist < _CENTRE
    dist = np.where(centre, 1.0, dist)
    rho = np.where(centre, 1.0, np.hypot(ex / a, ey / b))
    # h = dist - SCALE dist / rho: the partial derivatives in dist and in rho.
    h_dist, h_rho = 1.0 - SCALE / rho, SCALE * dist / rho**2
    # d rho = (e_x / a^2 d e_x + e_y / b^2 d e_y) / rho, with d e = R(-theta) d p.
    fx, fy = ex / (a * a * rho), ey / (b * b * rho)
    gx = h_dist * dx / dist + h_rho * (c * fx - s * fy)
    gy = h_dist * dy / dist + h_rho * (s * fx + c * fy)
    grad_a, grad_b = -h_rho * ex * fx / a, -h_rho * ey * fy / b
    grad_th = h_rho * (fx * ey - fy * ex)
    value = dist - SCALE * dist / rho - clearance
    gx, gy = np.where(centre, -s, gx), np.where(centre, c, gy)
    value = np.where(centre, -SCALE * b - clearance, value)
    grad_a = np.where(centre, 0.0, grad_a)
    grad_b = np.where(centre, -SCALE, grad_b)
    grad_th = np.where(centre, 0.0, grad_th)
    grad_point = np.column_stack((gx, gy))
    return BarrierValues(value, grad_point, np.column_stack((-grad_point, grad_a, grad_b, grad_th)))


def scaled_radial_barrier_sx(point: ca.SX, ellipse: ca.SX, clearance: ca.SX | float) -> ca.SX:
    """CasADi form: the same ``h`` of one symbolic point and ellipse."""
    dx, dy = point[0] - ellipse[0], point[1] - ellipse[1]
    c, s = ca.cos(ellipse[4]), ca.sin(ellipse[4])
    ex, ey = (c * dx + s * dy) / ellipse[2], (-s * dx + c * dy) / ellipse[3]
    dist = ca.sqrt(dx * dx + dy * dy + _GUARD_SQ)
    rho = ca.sqrt(ex * ex + ey * ey + _GUARD_SQ)
    return dist * (1.0 - SCALE / rho) - clearance


SCALED_RADIAL = register_barrier(Barrier(NAME, scaled_radial_barrier, scaled_radial_barrier_sx))
