"""Ellipse barrier functions and the continuous D-CBF condition on a look-ahead point.

Everything here is pure numpy and vectorized over obstacles, so the MPC (CasADi) and the
safety QP share one definition of the barrier. An obstacle is a row
``[x_c, y_c, a, b, theta]`` (centre [m], semi-axes [m], major-axis angle [rad]).

Two distance models are offered (docs/method.md, section 2):

- ``"radial"`` (the paper's eq. Z-CBF-MBE with the corrected polar radius):
  ``h = ||p - c|| - l(Theta) - clearance``, ``l = a b / sqrt(b^2 cos^2 Theta + a^2 sin^2 Theta)``,
  ``Theta = atan2(p_y - y_c, p_x - x_c) - theta``. It is the distance to the boundary point on
  the ray centre -> robot, so outside the ellipse it is never below the true distance
  (optimistic), and inside it is never above the true signed distance.
- ``"exact"``: the signed Euclidean distance to the ellipse (negative inside), from a robust
  closest-point iteration (curvature/evolute iteration followed by Newton polishing).

Degenerate case ``p == c`` (both models): the direction centre -> robot is undefined. We
take the minor-axis direction, the shortest way out of the ellipse; then both models give
``h = -b - clearance`` (the exact signed distance of the centre) and the position gradient is
the unit minor-axis vector, so a CBF pushes the robot out along the shortest path.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

DISTANCE_MODELS = ("radial", "exact")

# Below this centre distance [m] the direction centre -> point is treated as undefined.
_DEGENERATE_DISTANCE = 1e-12
_CURVATURE_ITERATIONS = 4
_NEWTON_ITERATIONS = 3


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


def radial_barrier(point: np.ndarray, ellipses: np.ndarray, clearance: float) -> BarrierValues:
    """The paper's barrier ``||p - c|| - l(Theta) - clearance`` with analytic gradients.

    Args:
        point: the point ``p`` [m], shape ``(2,)``.
        ellipses: obstacles, shape ``(n, 5)``.
        clearance: ``R_safe + r`` (plus the look-ahead distance) [m].
    """
    xc, yc, a, b, th = _unpack(ellipses)
    dx, dy = point[0] - xc, point[1] - yc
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


def radial_barrier_values(points: np.ndarray, ellipses: np.ndarray, clearance: float) -> np.ndarray:
    """Values of :func:`radial_barrier` for many points at once, ``(m, n)`` [m], no gradients.

    For callers that test whole paths (the detour planner) rather than one look-ahead point.

    Args:
        points: ``(m, 2)`` points [m].
        ellipses: obstacles, shape ``(n, 5)``.
        clearance: subtracted from the radial distance [m].
    """
    xc, yc, a, b, th = _unpack(ellipses)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    dx, dy = points[:, :1] - xc, points[:, 1:] - yc
    dist = np.hypot(dx, dy)
    degenerate = dist < _DEGENERATE_DISTANCE
    safe_dist = np.where(degenerate, 1.0, dist)
    cth, sth = np.cos(th), np.sin(th)
    ux = np.where(degenerate, -sth, dx / safe_dist)
    uy = np.where(degenerate, cth, dy / safe_dist)
    cos_t, sin_t = ux * cth + uy * sth, -ux * sth + uy * cth
    radius = a * b / np.sqrt((b * cos_t) ** 2 + (a * sin_t) ** 2)
    return np.where(degenerate, 0.0, dist) - radius - clearance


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

    The distance is negative when ``point`` is inside the ellipse.
    """
    xc, yc, a, b, th = _unpack(ellipses)
    a, b, th, _ = _major_first(a, b, th)
    q_loc, _, sign, rot = _exact_local(point, xc, yc, a, b, th)
    cth, sth = rot
    qx = xc + cth * q_loc[0] - sth * q_loc[1]
    qy = yc + sth * q_loc[0] + cth * q_loc[1]
    dist = sign * np.hypot(point[0] - qx, point[1] - qy)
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
    dx, dy = point[0] - xc, point[1] - yc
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
        point: the point ``p`` [m], shape ``(2,)``.
        ellipses: obstacles, shape ``(n, 5)``.
        clearance: ``R_safe + r`` (plus the look-ahead distance) [m].
    """
    xc, yc, a, b, th = _unpack(ellipses)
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


def barrier(
    point: np.ndarray, ellipses: np.ndarray, clearance: float, model: str = "radial"
) -> BarrierValues:
    """Dispatch to :func:`radial_barrier` or :func:`exact_barrier` by ``model``."""
    if model == "radial":
        return radial_barrier(point, ellipses, clearance)
    if model == "exact":
        return exact_barrier(point, ellipses, clearance)
    raise ValueError(f"distance model must be one of {DISTANCE_MODELS}, got {model!r}")


def lookahead_point(pose: np.ndarray, lookahead: float) -> tuple[np.ndarray, np.ndarray]:
    """Look-ahead point ``z`` [m] and ``dz/du`` (2x2) for the unicycle at ``pose``.

    ``z = (x + L cos th, y + L sin th)``, ``dz/dt = [[cos th, -L sin th], [sin th, L cos th]] u``
    with ``u = (v, w)``: with ``L > 0`` both inputs appear in ``Lg h`` (relative degree one
    in ``w`` too), so the one-step QP can steer, not only brake (docs/method.md, section 3).
    """
    x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
    c, s = np.cos(th), np.sin(th)
    z = np.array([x + lookahead * c, y + lookahead * s])
    jacobian = np.array([[c, -lookahead * s], [s, lookahead * c]])
    return z, jacobian


class CBFRows(NamedTuple):
    """Ingredients of ``Lg h u + eps + alpha(h) >= 0`` for ``n`` obstacles (``Lf h = 0``).

    Attributes:
        value: barrier ``h`` at the look-ahead point, ``(n,)`` [m].
        lg: ``Lg h``, ``(n, 2)`` (row ``i`` dotted with ``u = (v, w)`` gives ``dh_i/dt``).
        eps: obstacle-motion term ``dh/dx_obs . dx_obs/dt``, ``(n,)`` [m/s].
    """

    value: np.ndarray
    lg: np.ndarray
    eps: np.ndarray


def cbf_rows(
    pose: np.ndarray,
    ellipses: np.ndarray,
    obstacle_rates: np.ndarray,
    clearance: float,
    lookahead: float,
    model: str = "radial",
    backend: str = "numpy",
) -> CBFRows:
    """Barrier values, ``Lg h`` and the D-CBF ``eps`` term on the look-ahead point.

    The unicycle is driftless, so ``Lf h = 0`` and ``dh/dt = Lg h u + eps``. Broken rows
    (NaN, zero semi-axes) give non-finite entries, never warnings or errors.

    Args:
        pose: robot pose ``(x [m], y [m], theta [rad])``.
        ellipses: obstacles, shape ``(n, 5)``.
        obstacle_rates: ``d[x_c, y_c, a, b, theta]/dt`` per obstacle, shape ``(n, 5)``
            (zero rows for static obstacles).
        clearance: ``R_safe + r + L`` [m]: the look-ahead disc of radius ``r + L`` covers
            the body.
        lookahead: look-ahead distance ``L`` [m], >= 0.
        model: ``"radial"`` or ``"exact"``.
        backend: ``"numba"`` runs the radial model in one compiled loop
            (:func:`zcbf_gym.control.kernels.radial_cbf_rows`); ``"numpy"`` (this code, the
            reference) otherwise and always for the exact model.
    """
    if backend == "numba" and model == "radial":
        from zcbf_gym.control.kernels import radial_cbf_rows  # numba is imported on demand

        ellipses = np.asarray(ellipses, dtype=np.float64).reshape(-1, 5)
        rates = np.asarray(obstacle_rates, dtype=np.float64).reshape(-1, 5)
        pose = np.asarray(pose, dtype=np.float64)
        return CBFRows(*radial_cbf_rows(pose, ellipses, rates, float(clearance),
                                        float(lookahead)))  # fmt: skip
    with np.errstate(all="ignore"):
        z, jacobian = lookahead_point(pose, lookahead)
        values = barrier(z, ellipses, clearance, model)
        lg = values.grad_point @ jacobian
        rates = np.asarray(obstacle_rates).reshape(-1, 5)
        eps = np.einsum("ij,ij->i", values.grad_obstacle, rates)
    return CBFRows(values.value, lg, eps)
