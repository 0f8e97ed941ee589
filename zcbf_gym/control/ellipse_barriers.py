"""The built-in ellipse barriers, each in its numpy and its CasADi form side by side.

:mod:`barriers` registers them (``"radial"``, ``"exact"``) as :class:`barriers.Barrier`
objects; the safety QP's rows use the numpy forms (and the compiled radial kernel of
:mod:`kernels`), the backup MPC's discrete D-CBF rows the CasADi forms. An obstacle is a row
``[x_c, y_c, a, b, theta]`` (centre [m], semi-axes [m], major-axis angle [rad]). Every form
is ``h = d(p, E) - clearance``: a distance model ``d`` minus the clearance [m].

The numpy forms take one point ``(2,)`` against ``n`` ellipses ``(n, 5)``, or ``n`` points
``(n, 2)`` paired row by row with them, and return :class:`BarrierValues` (value and
analytic gradients), vectorized over the rows. The CasADi forms take one symbolic point
``(2,)`` and one symbolic ellipse ``(5,)`` and return the symbolic ``h``.

Two distance models (docs/method.md, section 2):

- ``"radial"`` (the paper's eq. Z-CBF-MBE with the corrected polar radius):
  ``h = ||p - c|| - l(Theta) - clearance``, ``l = a b / sqrt(b^2 cos^2 Theta + a^2 sin^2 Theta)``,
  ``Theta = atan2(p_y - y_c, p_x - x_c) - theta``. It is the distance to the boundary point on
  the ray centre -> robot, so outside the ellipse it is never below the true distance
  (optimistic), and inside it is never above the true signed distance.
- ``"exact"``: the signed Euclidean distance to the ellipse (negative inside), from a robust
  closest-point iteration (curvature/evolute iteration followed by Newton polishing). Its
  CasADi form unrolls the same iteration, so both forms agree to round-off.

Degenerate case ``p == c`` (both models): the direction centre -> robot is undefined. We
take the minor-axis direction, the shortest way out of the ellipse; then both models give
``h = -b - clearance`` (the exact signed distance of the centre) and the position gradient is
the unit minor-axis vector, so a CBF pushes the robot out along the shortest path.
"""

from __future__ import annotations

from typing import NamedTuple

import casadi as ca
import numpy as np

# Below this centre distance [m] the direction centre -> point is treated as undefined.
_DEGENERATE_DISTANCE = 1e-12
_CURVATURE_ITERATIONS = 4
_NEWTON_ITERATIONS = 3
# CasADi radial form: guards sqrt() at the ellipse centre so h and its derivatives stay finite.
_DISTANCE_EPS_SQ = 1e-12


class BarrierValues(NamedTuple):
    """Barrier values and analytic gradients for ``n`` obstacles.

    Attributes:
        value: ``h`` per obstacle, shape ``(n,)`` [m].
        grad_point: ``dh/dp`` with respect to the point ``p``, shape ``(n, 2)``.
        grad_obstacle: ``dh/d[x_c, y_c, a, b, theta]``, shape ``(n, 5)``.
    """

    value: np.ndarray
    grad_point: np.ndarray
    grad_obstacle: np.ndarray


def polar_radius(a: np.ndarray, b: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Distance [m] from an ellipse's centre to its boundary at ``angle`` from the major axis.

    This is the corrected l(Theta) of docs/method.md (the paper prints ``a^2 b`` in the numerator).
    """
    cos_t, sin_t = np.cos(angle), np.sin(angle)
    return a * b / np.sqrt((b * cos_t) ** 2 + (a * sin_t) ** 2)


def _unpack(ellipses: np.ndarray) -> tuple[np.ndarray, ...]:
    ellipses = np.asarray(ellipses, dtype=np.float64).reshape(-1, 5)
    return tuple(ellipses[:, i] for i in range(5))


def _major_first(
    a: np.ndarray, b: np.ndarray, th: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Swap the axes where ``a < b`` (rotating by pi/2) so the closest-point code sees a >= b."""
    swap = a < b
    return np.where(swap, b, a), np.where(swap, a, b), np.where(swap, th + 0.5 * np.pi, th), swap


# ---- radial ---------------------------------------------------------------------------------
def radial_barrier(point: np.ndarray, ellipses: np.ndarray, clearance: float) -> BarrierValues:
    """The paper's barrier ``||p - c|| - l(Theta) - clearance`` with analytic gradients.

    Args:
        point: the point ``p`` [m], shape ``(2,)``, or one point per ellipse ``(n, 2)``.
        ellipses: obstacles, shape ``(n, 5)``.
        clearance: ``R_safe + r`` (plus the look-ahead distance) [m].
    """
    xc, yc, a, b, th = _unpack(ellipses)
    point = np.asarray(point, dtype=np.float64)
    dx, dy = point[..., 0] - xc, point[..., 1] - yc
    dist = np.hypot(dx, dy)
    degenerate = dist < _DEGENERATE_DISTANCE
    cth, sth = np.cos(th), np.sin(th)
    safe_dist = np.where(degenerate, 1.0, dist)
    # Unit vector centre -> point; the minor axis where it is undefined (module docstring).
    ux = np.where(degenerate, -sth, dx / safe_dist)
    uy = np.where(degenerate, cth, dy / safe_dist)
    cos_t = ux * cth + uy * sth  # cos(Theta), Theta measured from the major axis
    sin_t = -ux * sth + uy * cth
    denom = (b * cos_t) ** 2 + (a * sin_t) ** 2
    root = np.sqrt(denom)
    denom_15 = denom * root
    radius = a * b / root
    dl_dangle = -a * b * (a * a - b * b) * sin_t * cos_t / denom_15
    dl_da = b**3 * cos_t**2 / denom_15
    dl_db = a**3 * sin_t**2 / denom_15
    # dTheta/dp = (-uy, ux) / dist; at the degenerate point dl/dTheta = 0 by the choice above.
    tangential = np.where(degenerate, 0.0, dl_dangle / safe_dist)
    grad_point = np.column_stack((ux + tangential * uy, uy - tangential * ux))
    grad_obstacle = np.column_stack((-grad_point, -dl_da, -dl_db, dl_dangle))
    value = np.where(degenerate, 0.0, dist) - radius - clearance
    return BarrierValues(value, grad_point, grad_obstacle)


def radial_barrier_sx(point: ca.SX, ellipse: ca.SX, clearance: ca.SX | float) -> ca.SX:
    """CasADi form of :func:`radial_barrier`: ``h = ||p - c|| - l(Theta) - clearance``.

    With ``d = p - c`` rotated into the ellipse frame as ``(e_x, e_y)``, ``cos Theta =
    e_x / ||d||``, so ``l = a b ||d|| / sqrt(b^2 e_x^2 + a^2 e_y^2)``: no atan2, exact
    derivatives (a 1e-12 m^2 guard under each root keeps them finite at the centre).

    Args:
        point: ``(p_x, p_y)`` [m].
        ellipse: ``(x_c, y_c, a, b, theta_ob)``.
        clearance: subtracted from the distance [m].
    """
    zx = point[0] - ellipse[0]
    zy = point[1] - ellipse[1]
    cos_ob, sin_ob = ca.cos(ellipse[4]), ca.sin(ellipse[4])
    ex = cos_ob * zx + sin_ob * zy
    ey = cos_ob * zy - sin_ob * zx
    a, b = ellipse[2], ellipse[3]
    distance = ca.sqrt(zx * zx + zy * zy + _DISTANCE_EPS_SQ)
    scaled = ca.sqrt(b * b * ex * ex + a * a * ey * ey + _DISTANCE_EPS_SQ)
    return distance * (1.0 - a * b / scaled) - clearance


def radial_contour(ellipses: np.ndarray, clearance: float, angles: np.ndarray) -> np.ndarray:
    """``(n, k, 2)`` points where the radial barrier is 0: ``l(Theta) + clearance`` from each
    centre, at ``angles`` ``(k,)`` [rad] from the major axis (closed form)."""
    x, y, a, b, theta = (ellipses[:, i : i + 1] for i in range(5))
    radius = polar_radius(a, b, angles[None, :]) + clearance
    direction = theta + angles[None, :]
    return np.stack((x + radius * np.cos(direction), y + radius * np.sin(direction)), axis=-1)


# ---- exact ----------------------------------------------------------------------------------
def _closest_point_first_quadrant(
    px: np.ndarray, py: np.ndarray, a: np.ndarray, b: np.ndarray
) -> np.ndarray:
    """Parameter ``s`` in ``[0, pi/2]`` of the closest point ``(a cos s, b sin s)`` to ``(px, py)``.

    ``px, py >= 0``. The evolute iteration (approximate the ellipse by its osculating circle
    at the current guess, move the guess to where the ray from the centre of curvature
    through ``p`` hits that circle) converges globally, inside and outside; Newton steps on
    the closest-point equation ``g(s) = (b^2 - a^2) sin s cos s + a px sin s - b py cos s = 0``
    then polish it to machine precision.
    """
    tx = np.full_like(px, np.sqrt(0.5))
    ty = tx.copy()
    diff = a * a - b * b
    for _ in range(_CURVATURE_ITERATIONS):
        ex = diff * tx**3 / a
        ey = -diff * ty**3 / b
        r = np.hypot(a * tx - ex, b * ty - ey)
        q = np.maximum(np.hypot(px - ex, py - ey), 1e-300)
        tx = np.clip(((px - ex) * r / q + ex) / a, 0.0, 1.0)
        ty = np.clip(((py - ey) * r / q + ey) / b, 0.0, 1.0)
        norm = np.hypot(tx, ty)
        norm = np.where(norm > 0.0, norm, 1.0)
        tx, ty = tx / norm, ty / norm
    s = np.arctan2(ty, tx)
    # On the major axis the closest-point equation has a root of growing multiplicity near
    # the evolute's cusp px = (a^2 - b^2) / a, where Newton slows down: use the closed form.
    on_axis = py <= 1e-12 * a
    cusp = diff / a
    axis_s = np.arccos(
        np.clip(np.where(px < cusp, a * px / np.where(diff > 0, diff, 1.0), 1.0), 0, 1)
    )
    for _ in range(_NEWTON_ITERATIONS):
        sin_s, cos_s = np.sin(s), np.cos(s)
        g = -diff * sin_s * cos_s + a * px * sin_s - b * py * cos_s
        dg = -diff * (cos_s * cos_s - sin_s * sin_s) + a * px * cos_s + b * py * sin_s
        # Near a minimum of the squared distance g' > 0; elsewhere keep the evolute guess.
        step = np.where(dg > 1e-12 * (a * a + b * b), g / np.where(dg > 0, dg, 1.0), 0.0)
        s = np.clip(s - step, 0.0, 0.5 * np.pi)
    return np.where(on_axis, axis_s, s)


def closest_points(point: np.ndarray, ellipses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest boundary points (world frame, ``(n, 2)``) and signed distances ``(n,)`` [m].

    The distance is negative when ``point`` (``(2,)``, or ``(n, 2)`` row by row) is inside
    the ellipse.
    """
    xc, yc, a, b, th = _unpack(ellipses)
    point = np.asarray(point, dtype=np.float64)
    a, b, th, _ = _major_first(a, b, th)
    q_loc, _, sign, rot = _exact_local(point, xc, yc, a, b, th)
    cth, sth = rot
    qx = xc + cth * q_loc[0] - sth * q_loc[1]
    qy = yc + sth * q_loc[0] + cth * q_loc[1]
    dist = sign * np.hypot(point[..., 0] - qx, point[..., 1] - qy)
    return np.column_stack((qx, qy)), dist


def _exact_local(
    point: np.ndarray,
    xc: np.ndarray,
    yc: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    th: np.ndarray,
) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray], np.ndarray, tuple]:
    """Closest point in the ellipse frame, the point in that frame, the inside sign, (cos, sin)."""
    cth, sth = np.cos(th), np.sin(th)
    dx, dy = point[..., 0] - xc, point[..., 1] - yc
    xl = cth * dx + sth * dy
    yl = -sth * dx + cth * dy
    px, py = np.abs(xl), np.abs(yl)
    # At the centre pick the minor-axis point (module docstring); the iteration would be
    # equally happy with either tie, this makes the choice explicit and deterministic.
    at_centre = np.hypot(px, py) < _DEGENERATE_DISTANCE
    s = np.where(at_centre, 0.5 * np.pi, _closest_point_first_quadrant(px, py, a, b))
    q_x = np.where(xl < 0.0, -1.0, 1.0) * a * np.cos(s)
    q_y = np.where(yl < 0.0, -1.0, 1.0) * b * np.sin(s)
    inside = (xl / a) ** 2 + (yl / b) ** 2 < 1.0
    sign = np.where(inside, -1.0, 1.0)
    return (q_x, q_y), (xl, yl), sign, (cth, sth)


def exact_barrier(point: np.ndarray, ellipses: np.ndarray, clearance: float) -> BarrierValues:
    """Signed Euclidean distance to each ellipse minus ``clearance``, with analytic gradients.

    The gradient with respect to ``p`` is the outward unit normal at the closest point
    (valid inside and outside). By the envelope theorem the gradient with respect to the
    obstacle parameters is ``-n . dq/dparam`` at the fixed closest-point parameter.

    Args:
        point: the point ``p`` [m], shape ``(2,)``, or one point per ellipse ``(n, 2)``.
        ellipses: obstacles, shape ``(n, 5)``.
        clearance: ``R_safe + r`` (plus the look-ahead distance) [m].
    """
    xc, yc, a, b, th = _unpack(ellipses)
    point = np.asarray(point, dtype=np.float64)
    a, b, th, swapped = _major_first(a, b, th)
    (q_x, q_y), (xl, yl), sign, (cth, sth) = _exact_local(point, xc, yc, a, b, th)
    dist = sign * np.hypot(xl - q_x, yl - q_y)
    nx, ny = q_x / (a * a), q_y / (b * b)
    norm = np.hypot(nx, ny)
    nx, ny = nx / norm, ny / norm
    grad_point = np.column_stack((cth * nx - sth * ny, sth * nx + cth * ny))
    grad_a, grad_b = -nx * q_x / a, -ny * q_y / b
    grad_obstacle = np.column_stack(
        (
            -grad_point,
            np.where(swapped, grad_b, grad_a),
            np.where(swapped, grad_a, grad_b),
            nx * q_y - ny * q_x,
        )
    )
    return BarrierValues(dist - clearance, grad_point, grad_obstacle)


def _clip_sx(value: ca.SX, low: float, high: float) -> ca.SX:
    return ca.fmin(ca.fmax(value, low), high)


def _closest_parameter_sx(px: ca.SX, py: ca.SX, a: ca.SX, b: ca.SX) -> ca.SX:
    """:func:`_closest_point_first_quadrant` unrolled symbolically (same steps, same guards)."""
    tx = ty = ca.sqrt(0.5)
    diff = a * a - b * b
    for _ in range(_CURVATURE_ITERATIONS):
        ex, ey = diff * tx**3 / a, -diff * ty**3 / b
        r = ca.sqrt((a * tx - ex) ** 2 + (b * ty - ey) ** 2)
        q = ca.fmax(ca.sqrt((px - ex) ** 2 + (py - ey) ** 2), 1e-300)
        tx = _clip_sx(((px - ex) * r / q + ex) / a, 0.0, 1.0)
        ty = _clip_sx(((py - ey) * r / q + ey) / b, 0.0, 1.0)
        norm = ca.sqrt(tx * tx + ty * ty)
        norm = ca.if_else(norm > 0.0, norm, 1.0)
        tx, ty = tx / norm, ty / norm
    s = ca.atan2(ty, tx)
    cusp = diff / a
    # Beyond the cusp the closed form is s = 0: written as a branch, not acos(1), whose
    # infinite derivative would turn the (unused) branch's sensitivities into NaN.
    ratio = _clip_sx(a * px / ca.if_else(diff > 0, diff, 1.0), 0.0, 1.0)
    axis_s = ca.if_else(px < cusp, ca.acos(ratio), 0.0)
    for _ in range(_NEWTON_ITERATIONS):
        sin_s, cos_s = ca.sin(s), ca.cos(s)
        g = -diff * sin_s * cos_s + a * px * sin_s - b * py * cos_s
        dg = -diff * (cos_s * cos_s - sin_s * sin_s) + a * px * cos_s + b * py * sin_s
        step = ca.if_else(dg > 1e-12 * (a * a + b * b), g / ca.if_else(dg > 0, dg, 1.0), 0.0)
        s = _clip_sx(s - step, 0.0, 0.5 * np.pi)
    return ca.if_else(py <= 1e-12 * a, axis_s, s)


def exact_barrier_sx(point: ca.SX, ellipse: ca.SX, clearance: ca.SX | float) -> ca.SX:
    """CasADi form of :func:`exact_barrier`: the signed distance to the ellipse minus
    ``clearance``, by the same closest-point iteration (unrolled, fixed step counts).

    The distance's root is guarded (``max(d^2, 1e-24)``) so its derivative stays finite on
    the boundary itself; elsewhere the value is the numpy form's to round-off. The unrolled
    iteration makes its graph an order of magnitude larger than the radial form's, and the
    backup MPC's solves with it as much slower.

    Args:
        point: ``(p_x, p_y)`` [m].
        ellipse: ``(x_c, y_c, a, b, theta_ob)``.
        clearance: subtracted from the distance [m].
    """
    swap = ellipse[2] < ellipse[3]
    a = ca.if_else(swap, ellipse[3], ellipse[2])
    b = ca.if_else(swap, ellipse[2], ellipse[3])
    th = ca.if_else(swap, ellipse[4] + 0.5 * np.pi, ellipse[4])
    cth, sth = ca.cos(th), ca.sin(th)
    dx, dy = point[0] - ellipse[0], point[1] - ellipse[1]
    px, py = ca.fabs(cth * dx + sth * dy), ca.fabs(-sth * dx + cth * dy)
    at_centre = px * px + py * py < _DEGENERATE_DISTANCE**2
    s = ca.if_else(at_centre, 0.5 * np.pi, _closest_parameter_sx(px, py, a, b))
    offset_sq = (px - a * ca.cos(s)) ** 2 + (py - b * ca.sin(s)) ** 2
    inside = (px / a) ** 2 + (py / b) ** 2 < 1.0
    sign = ca.if_else(inside, -1.0, 1.0)
    return sign * ca.sqrt(ca.fmax(offset_sq, 1e-24)) - clearance


# ---- any form -------------------------------------------------------------------------------
def values_at(form, points: np.ndarray, ellipses: np.ndarray, clearance: float) -> np.ndarray:
    """Values of a numpy ``form`` for broadcast ``points (..., 2)`` and ``ellipses (..., 5)``.

    The leading shapes broadcast (``points[:, None]`` against ``ellipses[None]`` gives every
    point against every ellipse); the pairs go through ``form`` in one vectorized call.
    """
    points = np.asarray(points, dtype=np.float64)
    ellipses = np.asarray(ellipses, dtype=np.float64)
    shape = np.broadcast_shapes(points.shape[:-1], ellipses.shape[:-1])
    pairs_p = np.broadcast_to(points, (*shape, 2)).reshape(-1, 2)
    pairs_e = np.broadcast_to(ellipses, (*shape, 5)).reshape(-1, 5)
    with np.errstate(all="ignore"):
        return form(pairs_p, pairs_e, clearance).value.reshape(shape)


def radial_barrier_values(points: np.ndarray, ellipses: np.ndarray, clearance: float) -> np.ndarray:
    """Values of :func:`radial_barrier` for many points at once, ``(m, n)`` [m], no gradients.

    For callers that test whole paths rather than one look-ahead point.

    Args:
        points: ``(m, 2)`` points [m].
        ellipses: obstacles, shape ``(n, 5)``.
        clearance: subtracted from the radial distance [m].
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    ellipses = np.asarray(ellipses, dtype=np.float64).reshape(-1, 5)
    return values_at(radial_barrier, points[:, None], ellipses[None], clearance)
