"""The barrier registry, and the continuous D-CBF rows on a look-ahead point.

A :class:`Barrier` is one distance model ``h = d(p, E) - clearance`` [m] of a point ``p``
against an ellipse ``E = [x_c, y_c, a, b, theta]``, held once in every form the package
uses: its numpy form (value and gradients, vectorized over the tracks) for the safety QP's
rows (:func:`cbf_rows`), the detour planner and the overlays; its CasADi form for the backup
MPC's discrete D-CBF rows (:mod:`mpc_model`); optionally a compiled numba kernel of the QP
rows. ``FilterConfig.distance_model`` names one, and every part of the filter reads that one.

Built in (forms in :mod:`ellipse_barriers`, docs/method.md, section 2): ``"radial"`` (the
paper's barrier with the corrected polar radius, and the numba kernel of :mod:`kernels`)
and ``"exact"`` (the signed point-to-ellipse distance). Add one with
:func:`register_barrier`; :func:`get_barrier` and :func:`barrier_names` read the registry.
Register before building the filters that use it (a ``SafeMPC`` compiles its barrier once).
The registry is per process: worker processes (vector envs, the evaluation's pool) must
import the registering module too (else building a filter there raises the unknown name).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from zcbf_gym.common.validation import check_bool, check_choice, check_instance
from zcbf_gym.control.ellipse_barriers import (
    BarrierValues,
    closest_points,
    exact_barrier,
    exact_barrier_sx,
    polar_radius,
    radial_barrier,
    radial_barrier_sx,
    radial_barrier_values,
    radial_contour,
    values_at,
)

__all__ = [
    "DISTANCE_MODELS",
    "Barrier",
    "BarrierValues",
    "CBFRows",
    "barrier",
    "barrier_names",
    "cbf_rows",
    "closest_points",
    "exact_barrier",
    "get_barrier",
    "lookahead_point",
    "polar_radius",
    "radial_barrier",
    "radial_barrier_values",
    "register_barrier",
    "resolve_barrier",
]

DISTANCE_MODELS = ("radial", "exact")
"""The built-in barriers' names; :func:`barrier_names` lists every registered one."""

NumpyForm = Callable[[np.ndarray, np.ndarray, float], BarrierValues]
CasadiForm = Callable[[Any, Any, Any], Any]
CompiledRows = Callable[
    [np.ndarray, np.ndarray, np.ndarray, float, float], tuple[np.ndarray, np.ndarray, np.ndarray]
]
ContourForm = Callable[[np.ndarray, float, np.ndarray], np.ndarray]

_CONTOUR_BISECTIONS = 60
_CONTOUR_DOUBLINGS = 30


@dataclass(frozen=True)
class Barrier:
    """One distance model ``h = d(p, E) - clearance``, in its numpy and CasADi forms.

    The clearance [m] is subtracted from a distance, never used otherwise (the backup MPC
    and the zone outlines rely on it: ``h(p, E, c + x) = h(p, E, c) - x``). ``h`` should
    grow with the distance from the ellipse, be negative at its centre and continuously
    differentiable where the filter uses it.

    Attributes:
        name: the registry key, the value of ``FilterConfig.distance_model``.
        numpy: ``numpy(point, ellipses, clearance) -> BarrierValues``: ``point`` ``(2,)``
            against ``ellipses`` ``(n, 5)``, or ``(n, 2)`` paired row by row; ``value``
            ``(n,)``, ``grad_point`` ``dh/dp`` ``(n, 2)``, ``grad_obstacle`` ``dh/dE``
            ``(n, 5)``. Vectorized over the rows (no Python loop over the obstacles).
        casadi: ``casadi(point, ellipse, clearance) -> SX``: the same ``h`` of one symbolic
            point ``(2,)`` and ellipse ``(5,)``, differentiable by CasADi (the backup MPC's
            D-CBF rows and their exact Hessians are built from it).
        numba: optional compiled ``(pose, ellipses, rates, clearance, lookahead) -> (h, Lg h,
            eps)`` of :func:`cbf_rows`; without one, ``backend="numba"`` runs the numpy form.
        contour: optional ``(ellipses (n, 5), clearance, angles (k,)) -> (n, k, 2)`` points
            where ``h = 0``, on the rays from each centre at ``angles`` [rad] from the major
            axis; without one, :meth:`contour_points` bisects along the rays.
    """

    name: str
    numpy: NumpyForm
    casadi: CasadiForm
    numba: CompiledRows | None = None
    contour: ContourForm | None = None

    def __post_init__(self) -> None:
        check_instance("Barrier", "name", self.name, str)
        if not self.name.strip() or self.name != self.name.strip():
            raise ValueError(
                f"Barrier.name must be a non-empty name without surrounding spaces, "
                f"got {self.name!r}"
            )
        for field, optional in (("numpy", False), ("casadi", False), ("numba", True),
                                ("contour", True)):  # fmt: skip
            form = getattr(self, field)
            if not (callable(form) or (optional and form is None)):
                allowed = "a callable or None" if optional else "a callable"
                raise TypeError(f"Barrier.{field} must be {allowed}, got {form!r}")

    def values_at(self, points: np.ndarray, ellipses: np.ndarray, clearance: float) -> np.ndarray:
        """``h`` [m] of broadcast ``points (..., 2)`` against ``ellipses (..., 5)`` (numpy form).

        ``points[:, None]`` against ``ellipses[None]`` gives every point against every
        ellipse, ``(m, n)``.
        """
        return values_at(self.numpy, points, ellipses, clearance)

    def contour_points(
        self, ellipses: np.ndarray, clearance: float, angles: np.ndarray
    ) -> np.ndarray:
        """``(n, k, 2)`` world points where ``h = 0`` along the rays from each centre at
        ``angles`` ``(k,)`` [rad] from the major axis (the zone outlines of the overlays).

        The :attr:`contour` form when given; else bisection of the numpy form on each ray
        (``h`` negative at the centre, positive far out), to ~1e-15 of the ray's scale.
        """
        ellipses = np.asarray(ellipses, dtype=np.float64).reshape(-1, 5)
        angles = np.asarray(angles, dtype=np.float64).reshape(-1)
        if self.contour is not None:
            return self.contour(ellipses, clearance, angles)
        centres = ellipses[:, None, :2]
        directions = ellipses[:, 4:5] + angles[None, :]
        rays = np.stack((np.cos(directions), np.sin(directions)), axis=-1)
        rows = np.broadcast_to(ellipses[:, None, :], (*directions.shape, 5))

        def h(radius: np.ndarray) -> np.ndarray:
            return self.values_at(centres + radius[..., None] * rays, rows, clearance)

        low = np.zeros(directions.shape)
        high = np.broadcast_to(ellipses[:, 2:4].max(axis=1)[:, None] + clearance + 1e-3,
                               directions.shape).copy()  # fmt: skip
        for _ in range(_CONTOUR_DOUBLINGS):
            short = ~(h(high) > 0.0)
            if not short.any():
                break
            high = np.where(short, 2.0 * high, high)
        for _ in range(_CONTOUR_BISECTIONS):
            middle = 0.5 * (low + high)
            outside = h(middle) > 0.0
            low, high = np.where(outside, low, middle), np.where(outside, middle, high)
        return centres + (0.5 * (low + high))[..., None] * rays


def _radial_compiled_rows(
    pose: np.ndarray, ellipses: np.ndarray, rates: np.ndarray, clearance: float, lookahead: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from zcbf_gym.control.kernels import radial_cbf_rows  # numba is imported on demand

    return radial_cbf_rows(pose, ellipses, rates, clearance, lookahead)


RADIAL = Barrier("radial", radial_barrier, radial_barrier_sx, _radial_compiled_rows,
                 radial_contour)  # fmt: skip
EXACT = Barrier("exact", exact_barrier, exact_barrier_sx)
_REGISTRY: dict[str, Barrier] = {RADIAL.name: RADIAL, EXACT.name: EXACT}


def register_barrier(barrier: Barrier, *, replace: bool = False) -> Barrier:
    """Add ``barrier`` to the registry under ``barrier.name`` and return it.

    Raises:
        TypeError: ``barrier`` is not a :class:`Barrier`, or ``replace`` not a bool.
        ValueError: the name is taken and ``replace`` is False.
    """
    check_instance("", "barrier", barrier, Barrier)
    check_bool("", "replace", replace)
    if barrier.name in _REGISTRY and not replace:
        raise ValueError(
            f"a barrier named {barrier.name!r} is registered already; pass replace=True "
            f"to replace it (registered: {barrier_names()})"
        )
    _REGISTRY[barrier.name] = barrier
    return barrier


def barrier_names() -> tuple[str, ...]:
    """The registered barriers' names, in registration order (the built-ins first)."""
    return tuple(_REGISTRY)


def get_barrier(name: str) -> Barrier:
    """The registered barrier called ``name``.

    Raises:
        TypeError: ``name`` is not a string.
        ValueError: no barrier of that name (the message lists the registered ones).
    """
    return _REGISTRY[check_choice("", "distance model", name, barrier_names())]


def resolve_barrier(barrier: str | Barrier) -> Barrier:
    """``barrier`` itself, or the registered barrier of that name (:func:`get_barrier`)."""
    if isinstance(barrier, Barrier):
        return barrier
    found = _REGISTRY.get(barrier) if isinstance(barrier, str) else None
    return get_barrier(barrier) if found is None else found


def barrier(
    point: np.ndarray, ellipses: np.ndarray, clearance: float, model: str | Barrier = "radial"
) -> BarrierValues:
    """The numpy form of the barrier ``model`` (a registered name or a :class:`Barrier`)."""
    return resolve_barrier(model).numpy(point, ellipses, clearance)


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
    model: str | Barrier = "radial",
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
        model: a registered barrier's name or a :class:`Barrier`.
        backend: ``"numba"`` runs the barrier's compiled form where it has one (the radial
            model: :func:`zcbf_gym.control.kernels.radial_cbf_rows`); ``"numpy"`` (the
            reference) runs its numpy form, as ``"numba"`` does for the others.
    """
    form = resolve_barrier(model)
    if backend == "numba" and form.numba is not None:
        ellipses = np.asarray(ellipses, dtype=np.float64).reshape(-1, 5)
        rates = np.asarray(obstacle_rates, dtype=np.float64).reshape(-1, 5)
        pose = np.asarray(pose, dtype=np.float64)
        return CBFRows(*form.numba(pose, ellipses, rates, float(clearance), float(lookahead)))
    with np.errstate(all="ignore"):
        z, jacobian = lookahead_point(pose, lookahead)
        values = form.numpy(z, ellipses, clearance)
        lg = values.grad_point @ jacobian
        rates = np.asarray(obstacle_rates).reshape(-1, 5)
        eps = np.einsum("ij,ij->i", values.grad_obstacle, rates)
    return CBFRows(values.value, lg, eps)
