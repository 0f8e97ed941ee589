"""Barrier values, analytic gradients and the D-CBF rows on the look-ahead point."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar

from zcbf_gym.common import unicycle_step
from zcbf_gym.control.barriers import (
    barrier,
    cbf_rows,
    closest_points,
    exact_barrier,
    polar_radius,
    radial_barrier,
)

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
