"""Barrier values, analytic gradients, the D-CBF rows on the look-ahead point, the registry."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar

from zcbf_gym.common import unicycle_step
from zcbf_gym.control.barriers import (
    Barrier,
    barrier,
    barrier_names,
    cbf_rows,
    closest_points,
    exact_barrier,
    get_barrier,
    polar_radius,
    radial_barrier,
    register_barrier,
    resolve_barrier,
)
from zcbf_gym.control.config import FilterConfig

MODELS = ("radial", "exact")


def _boundary(ellipse: np.ndarray, t: np.ndarray) -> np.ndarray:
    xc, yc, a, b, th = ellipse
    c, s = np.cos(th), np.sin(th)
    x, y = a * np.cos(t), b * np.sin(t)
    return np.column_stack((xc + c * x - s * y, yc + s * x + c * y))


def _reference_distance(point: np.ndarray, ellipse: np.ndarray) -> float:
    """Unsigned distance by dense sampling refined with scipy's bounded scalar minimizer."""
    t = np.linspace(0.0, 2.0 * np.pi, 20001)
    d = np.hypot(*(_boundary(ellipse, t) - point).T)
    i = int(np.argmin(d))
    res = minimize_scalar(
        lambda s: float(np.hypot(*(_boundary(ellipse, np.array([s]))[0] - point))),
        bounds=(t[max(i - 1, 0)], t[min(i + 1, t.size - 1)]),
        method="bounded",
        options={"xatol": 1e-13},
    )
    return float(min(res.fun, d[i]))


def _inside(point: np.ndarray, ellipse: np.ndarray) -> bool:
    xc, yc, a, b, th = ellipse
    c, s = np.cos(th), np.sin(th)
    dx, dy = point[0] - xc, point[1] - yc
    return ((c * dx + s * dy) / a) ** 2 + ((-s * dx + c * dy) / b) ** 2 < 1.0


ellipse_strategy = st.tuples(
    st.floats(-2, 2), st.floats(-2, 2), st.floats(0.05, 2.0), st.floats(0.05, 1.0),
    st.floats(-np.pi, np.pi),
).map(lambda e: np.array([e[0], e[1], e[2], e[2] * e[3], e[4]]))  # fmt: skip
offset_strategy = st.tuples(st.floats(-5, 5), st.floats(-5, 5)).map(np.array)


@pytest.mark.parametrize("model", MODELS)
def test_circle_barrier_is_distance_minus_radius_and_clearance(model: str) -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        centre, radius = rng.uniform(-3, 3, 2), rng.uniform(0.05, 1.0)
        point = rng.uniform(-4, 4, 2)
        ellipse = np.array([[*centre, radius, radius, rng.uniform(-3, 3)]])
        values = barrier(point, ellipse, 0.15, model)
        dist = np.hypot(*(point - centre))
        assert values.value[0] == pytest.approx(dist - radius - 0.15, abs=1e-12)
        np.testing.assert_allclose(values.grad_point[0], (point - centre) / dist, atol=1e-12)


def test_polar_radius_lands_on_the_ellipse() -> None:
    """Corrected l(Theta) (NOTES.md erratum): c + l (cos, sin)(th + Theta) is on the boundary."""
    rng = np.random.default_rng(2)
    a, b = rng.uniform(0.2, 2, 100), rng.uniform(0.05, 0.2, 100)
    angle = rng.uniform(-np.pi, np.pi, 100)
    radius = polar_radius(a, b, angle)
    x, y = radius * np.cos(angle), radius * np.sin(angle)
    np.testing.assert_allclose((x / a) ** 2 + (y / b) ** 2, 1.0, atol=1e-12)
    # The printed a^2 b numerator is wrong whenever a != 1.
    printed = np.sqrt(a**2 * b * (1 + np.tan(angle) ** 2) / (b**2 + a**2 * np.tan(angle) ** 2))
    assert np.max(np.abs(printed - radius)) > 0.1


def test_radial_barrier_uses_atan2_from_centre_to_robot() -> None:
    ellipse = np.array([[1.0, 2.0, 0.8, 0.3, 0.4]])
    # A point on the major axis at distance 2 from the centre: l = a.
    point = np.array([1.0 + 2.0 * np.cos(0.4), 2.0 + 2.0 * np.sin(0.4)])
    assert radial_barrier(point, ellipse, 0.0).value[0] == pytest.approx(2.0 - 0.8)
    # On the minor axis: l = b.
    point = np.array([1.0 - 2.0 * np.sin(0.4), 2.0 + 2.0 * np.cos(0.4)])
    assert radial_barrier(point, ellipse, 0.0).value[0] == pytest.approx(2.0 - 0.3)


def test_exact_distance_matches_dense_reference() -> None:
    rng = np.random.default_rng(3)
    for k in range(300):
        a = rng.uniform(0.05, 2.0)
        ellipse = np.array([*rng.uniform(-1, 1, 2), a, a * rng.uniform(0.02, 1.0),
                            rng.uniform(-3, 3)])  # fmt: skip
        scale = rng.choice([0.05, 0.5, 1.0, 3.0]) * a
        point = ellipse[:2] + rng.normal(size=2) * scale
        if k % 5 == 0:  # on the major axis, where the closest point has a closed form
            point = ellipse[:2] + rng.uniform(-2, 2) * a * np.array(
                [np.cos(ellipse[4]), np.sin(ellipse[4])]
            )
        closest, signed = closest_points(point, ellipse[None])
        reference = _reference_distance(point, ellipse)
        assert abs(signed[0]) == pytest.approx(reference, abs=1e-9)
        assert (signed[0] < 0) == _inside(point, ellipse)
        xc, yc, a_, b_, th = ellipse
        local = np.array([[np.cos(th), np.sin(th)], [-np.sin(th), np.cos(th)]]) @ (
            closest[0] - [xc, yc]
        )
        assert (local[0] / a_) ** 2 + (local[1] / b_) ** 2 == pytest.approx(1.0, abs=1e-12)


@settings(max_examples=400, deadline=None)
@given(ellipse=ellipse_strategy, offset=offset_strategy)
def test_radial_is_never_below_exact_outside_and_never_above_inside(
    ellipse: np.ndarray, offset: np.ndarray
) -> None:
    point = ellipse[:2] + offset
    radial = radial_barrier(point, ellipse[None], 0.1).value[0]
    exact = exact_barrier(point, ellipse[None], 0.1).value[0]
    assert np.isfinite(radial) and np.isfinite(exact)
    if _inside(point, ellipse):
        assert radial <= exact + 1e-9
    else:
        assert radial >= exact - 1e-9


@pytest.mark.parametrize("model", MODELS)
def test_centre_of_the_ellipse_is_a_documented_degenerate_case(model: str) -> None:
    ellipse = np.array([[0.5, -0.2, 0.9, 0.4, 0.7]])
    values = barrier(np.array([0.5, -0.2]), ellipse, 0.2, model)
    assert values.value[0] == pytest.approx(-0.4 - 0.2)
    minor_axis = np.array([-np.sin(0.7), np.cos(0.7)])
    np.testing.assert_allclose(values.grad_point[0], minor_axis, atol=1e-12)
    assert np.all(np.isfinite(values.grad_obstacle))


def _numeric_gradients(point, ellipse, model, step=1e-6):
    def h(p, e):
        return barrier(p, e[None], 0.1, model).value[0]

    grad_p = np.array(
        [(h(point + step * d, ellipse) - h(point - step * d, ellipse)) / (2 * step)
         for d in np.eye(2)]
    )  # fmt: skip
    grad_e = np.array(
        [(h(point, ellipse + step * d) - h(point, ellipse - step * d)) / (2 * step)
         for d in np.eye(5)]
    )  # fmt: skip
    return grad_p, grad_e


@pytest.mark.parametrize("model", MODELS)
def test_analytic_gradients_match_finite_differences(model: str) -> None:
    rng = np.random.default_rng(4)
    checked = 0
    while checked < 200:
        a = rng.uniform(0.1, 1.5)
        ellipse = np.array([*rng.uniform(-1, 1, 2), a, a * rng.uniform(0.1, 0.95),
                            rng.uniform(-3, 3)])  # fmt: skip
        point = ellipse[:2] + rng.normal(size=2) * rng.choice([0.5, 1.0, 2.0]) * a
        if model == "exact" and _inside(point, ellipse):
            # Inside, the distance is not differentiable on the medial axis (a segment of
            # the major axis): stay a little away from it.
            local_y = -np.sin(ellipse[4]) * (point[0] - ellipse[0]) + np.cos(ellipse[4]) * (
                point[1] - ellipse[1]
            )
            if abs(local_y) < 0.05 * ellipse[3]:
                continue
        values = barrier(point, ellipse[None], 0.1, model)
        grad_p, grad_e = _numeric_gradients(point, ellipse, model)
        np.testing.assert_allclose(values.grad_point[0], grad_p, atol=2e-6)
        np.testing.assert_allclose(values.grad_obstacle[0], grad_e, atol=2e-6)
        checked += 1


def test_exact_handles_axes_given_in_either_order() -> None:
    ellipse = np.array([0.3, 0.1, 1.2, 0.4, 0.5])
    swapped = np.array([0.3, 0.1, 0.4, 1.2, 0.5 + np.pi / 2])
    rng = np.random.default_rng(5)
    for _ in range(50):
        point = rng.uniform(-2, 2, 2)
        first = exact_barrier(point, ellipse[None], 0.0)
        second = exact_barrier(point, swapped[None], 0.0)
        assert first.value[0] == pytest.approx(second.value[0], abs=1e-12)
        np.testing.assert_allclose(first.grad_point, second.grad_point, atol=1e-9)
        _, grad_e = _numeric_gradients(point, swapped, "exact")
        np.testing.assert_allclose(second.grad_obstacle[0], grad_e, atol=2e-6)


@pytest.mark.parametrize("model", MODELS)
def test_cbf_rows_predict_the_barrier_rate_along_the_unicycle(model: str) -> None:
    """Lg h u + eps equals d/dt h(z(x(t)), E(t)) for a moving obstacle."""
    rng = np.random.default_rng(6)
    lookahead, clearance, dt = 0.05, 0.2, 1e-6
    for _ in range(50):
        pose = np.array([*rng.uniform(-1, 1, 2), rng.uniform(-3, 3)])
        ellipse = np.array([[*(pose[:2] + rng.uniform(1, 2, 2)), 0.6, 0.25,
                             rng.uniform(-3, 3)]])  # fmt: skip
        rates = np.array([[*rng.uniform(-0.5, 0.5, 2), 0.0, 0.0, 0.0]])
        u = np.array([rng.uniform(-0.22, 0.22), rng.uniform(-2.8, 2.8)])
        rows = cbf_rows(pose, ellipse, rates, clearance, lookahead, model)

        def h_at(pose_t, ellipse_t):
            z = pose_t[:2] + lookahead * np.array([np.cos(pose_t[2]), np.sin(pose_t[2])])
            return barrier(z, ellipse_t, clearance, model).value[0]

        forward = h_at(unicycle_step(pose, u[0], u[1], dt), ellipse + rates * dt)
        backward = h_at(unicycle_step(pose, u[0], u[1], -dt), ellipse - rates * dt)
        rate = (forward - backward) / (2 * dt)
        assert rows.lg[0] @ u + rows.eps[0] == pytest.approx(rate, abs=1e-6)
        # Both inputs act on the look-ahead point: the w column is not identically zero.
        assert rows.value[0] == pytest.approx(h_at(pose, ellipse))


def test_lookahead_makes_turning_visible_to_the_barrier() -> None:
    pose = np.array([0.0, 0.0, 0.0])
    ellipse = np.array([[1.0, 0.3, 0.3, 0.3, 0.0]])
    with_lookahead = cbf_rows(pose, ellipse, np.zeros((1, 5)), 0.2, 0.05)
    without = cbf_rows(pose, ellipse, np.zeros((1, 5)), 0.2, 0.0)
    assert abs(with_lookahead.lg[0, 1]) > 1e-3
    assert without.lg[0, 1] == 0.0


def test_unknown_model_is_rejected() -> None:
    with pytest.raises(ValueError, match="distance model"):
        barrier(np.zeros(2), np.ones((1, 5)), 0.0, "manhattan")


# ---- the registry and the forms side by side ---------------------------------------------
def _random_pairs(rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Points and ellipses (either axis the major one), points off the centres."""
    a = rng.uniform(0.05, 2.0, count)
    b = a * rng.uniform(0.05, 1.0, count)
    swap = rng.random(count) < 0.5
    major, minor = np.where(swap, b, a), np.where(swap, a, b)
    centres, angles = rng.uniform(-2, 2, (count, 2)), rng.uniform(-np.pi, np.pi, count)
    ellipses = np.column_stack((centres, major, minor, angles))
    points = rng.uniform(-5, 5, (count, 2))
    far = np.hypot(*(points - ellipses[:, :2]).T) > 0.05
    return points[far], ellipses[far]


@pytest.mark.parametrize(("model", "atol"), [("radial", 1e-8), ("exact", 1e-12)])
def test_casadi_form_matches_the_numpy_form_at_random_points(model: str, atol: float) -> None:
    """Values and both gradients (CasADi's algorithmic ones against the analytic ones)."""
    import casadi as ca

    form = get_barrier(model)
    p, e, c = ca.SX.sym("p", 2), ca.SX.sym("e", 5), ca.SX.sym("c")
    h = form.casadi(p, e, c)
    evaluate = ca.Function("h", [p, e, c], [h, ca.gradient(h, p), ca.gradient(h, e)])
    points, ellipses = _random_pairs(np.random.default_rng(3), 400)
    expected = form.numpy(points, ellipses, 0.2)
    for i, (point, ellipse) in enumerate(zip(points, ellipses, strict=True)):
        value, grad_point, grad_ellipse = evaluate(point, ellipse, 0.2)
        assert float(value) == pytest.approx(expected.value[i], abs=atol)
        grad_point, grad_ellipse = grad_point.full().ravel(), grad_ellipse.full().ravel()
        np.testing.assert_allclose(grad_point, expected.grad_point[i], atol=1e-6)
        np.testing.assert_allclose(grad_ellipse, expected.grad_obstacle[i], atol=1e-6)


@pytest.mark.parametrize("model", MODELS)
def test_numpy_form_pairs_points_with_rows_and_broadcasts(model: str) -> None:
    form = get_barrier(model)
    points, ellipses = _random_pairs(np.random.default_rng(4), 30)
    one_by_one = np.array([form.numpy(p, e[None], 0.1).value[0]
                           for p, e in zip(points, ellipses, strict=True)])  # fmt: skip
    np.testing.assert_array_equal(form.numpy(points, ellipses, 0.1).value, one_by_one)
    grid = form.values_at(points[:, None], ellipses[None], 0.1)
    assert grid.shape == (len(points), len(ellipses))
    np.testing.assert_array_equal(grid[3], form.numpy(points[3], ellipses, 0.1).value)


@pytest.mark.parametrize("model", MODELS)
def test_contour_points_are_on_the_zero_level_set(model: str) -> None:
    form = get_barrier(model)
    ellipses = np.array([[0.5, -0.2, 0.6, 0.2, 0.4], [-1.0, 1.0, 0.1, 0.3, -1.0]])
    angles = np.linspace(0.0, 2.0 * np.pi, 24, endpoint=False)
    outline = form.contour_points(ellipses, 0.25, angles)
    assert outline.shape == (2, 24, 2)
    rows = np.broadcast_to(ellipses[:, None], (2, 24, 5))
    np.testing.assert_allclose(form.values_at(outline, rows, 0.25), 0.0, atol=1e-12)


def test_default_contour_bisection_matches_the_radial_closed_form() -> None:
    bisected = Barrier("radial-bisected", radial_barrier, get_barrier("radial").casadi)
    ellipses = np.array([[0.5, -0.2, 0.6, 0.2, 0.4]])
    angles = np.linspace(0.0, 2.0 * np.pi, 12, endpoint=False)
    np.testing.assert_allclose(bisected.contour_points(ellipses, 0.3, angles),
                               get_barrier("radial").contour_points(ellipses, 0.3, angles),
                               atol=1e-12)  # fmt: skip


def test_numba_backend_runs_the_numpy_form_of_a_barrier_without_a_kernel() -> None:
    plain = Barrier("exact-copy", exact_barrier, get_barrier("exact").casadi)
    pose, ellipses = np.array([0.1, -0.2, 0.5]), np.array([[1.0, 0.0, 0.4, 0.1, 0.7]])
    rates = np.array([[0.1, -0.2, 0.0, 0.0, 0.05]])
    numba = cbf_rows(pose, ellipses, rates, 0.2, 0.05, plain, backend="numba")
    numpy = cbf_rows(pose, ellipses, rates, 0.2, 0.05, "exact", backend="numpy")
    for got, expected in zip(numba, numpy, strict=True):
        np.testing.assert_array_equal(got, expected)


def test_builtins_are_registered() -> None:
    assert barrier_names()[:2] == ("radial", "exact")
    assert get_barrier("radial").numba is not None and get_barrier("exact").numba is None
    assert resolve_barrier(get_barrier("exact")) is get_barrier("exact")


def test_unknown_name_lists_the_registered_ones() -> None:
    with pytest.raises(ValueError, match=r"'radial', 'exact'.*got 'manhattan'"):
        get_barrier("manhattan")
    with pytest.raises(TypeError, match="distance model"):
        get_barrier(None)
    with pytest.raises(ValueError, match=r"FilterConfig\.distance_model.*'radial', 'exact'"):
        FilterConfig(distance_model="manhattan")
    with pytest.raises(TypeError, match=r"FilterConfig\.distance_model"):
        FilterConfig(distance_model=1)


@pytest.fixture
def scratch_registry(monkeypatch: pytest.MonkeyPatch) -> None:
    """Registrations made by the test are undone after it."""
    from zcbf_gym.control import barriers as module

    monkeypatch.setattr(module, "_REGISTRY", dict(module._REGISTRY))


@pytest.mark.usefixtures("scratch_registry")
def test_register_refuses_a_taken_name_unless_replacing() -> None:
    copy = Barrier("radial", exact_barrier, get_barrier("exact").casadi)
    with pytest.raises(ValueError, match="'radial' is registered already"):
        register_barrier(copy)
    assert get_barrier("radial") is not copy
    assert register_barrier(copy, replace=True) is copy
    assert get_barrier("radial") is copy


@pytest.mark.usefixtures("scratch_registry")
def test_a_registered_barrier_is_a_valid_distance_model() -> None:
    register_barrier(Barrier("custom", exact_barrier, get_barrier("exact").casadi))
    assert "custom" in barrier_names()
    assert FilterConfig(distance_model="custom").distance_model == "custom"
    point, ellipses = np.zeros(2), np.ones((1, 5))
    expected = exact_barrier(point, ellipses, 0.1).value
    np.testing.assert_array_equal(barrier(point, ellipses, 0.1, "custom").value, expected)


def test_register_checks_its_arguments() -> None:
    with pytest.raises(TypeError, match="barrier must be a Barrier"):
        register_barrier("radial")
    with pytest.raises(TypeError, match="replace must be a bool"):
        register_barrier(get_barrier("radial"), replace=1)


@pytest.mark.parametrize(
    ("fields", "error", "match"),
    [
        ({"name": 3}, TypeError, "Barrier.name"),
        ({"name": ""}, ValueError, "Barrier.name"),
        ({"name": " radial"}, ValueError, "Barrier.name"),
        ({"numpy": None}, TypeError, "Barrier.numpy must be a callable"),
        ({"casadi": "h"}, TypeError, "Barrier.casadi must be a callable"),
        ({"numba": 1.0}, TypeError, "Barrier.numba must be a callable or None"),
        ({"contour": "ring"}, TypeError, "Barrier.contour must be a callable or None"),
    ],
)
def test_bad_barrier_fields_are_refused(fields: dict, error: type, match: str) -> None:
    valid = {"name": "ok", "numpy": radial_barrier, "casadi": get_barrier("radial").casadi}
    with pytest.raises(error, match=match):
        Barrier(**{**valid, **fields})
