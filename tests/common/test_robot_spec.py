"""RobotSpec input set and action mapping; the exact unicycle step."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from zcbf_gym.common import ROBOT_PRESETS, RobotSpec, unicycle_step

BURGER = ROBOT_PRESETS["turtlebot3_burger"]


def test_burger_preset_matches_the_datasheet():
    assert (BURGER.v_max, BURGER.w_max, BURGER.radius) == (0.22, 2.84, 0.105)
    A, b = BURGER.input_set
    corners = np.array([[0.22, 2.84], [-0.22, -2.84], [0.22, -2.84]])
    assert np.all(corners @ A.T <= b + 1e-12)
    assert np.any(np.array([0.23, 0.0]) @ A.T > b)


def test_action_mapping_is_linear_and_clipped():
    np.testing.assert_allclose(BURGER.action_to_input([1, -1]), [0.22, -2.84])
    np.testing.assert_allclose(BURGER.action_to_input([0, 0]), [0.0, 0.0])
    np.testing.assert_allclose(BURGER.action_to_input([5, 0.5]), [0.22, 1.42])
    np.testing.assert_allclose(BURGER.input_to_action([0.11, -1.42]), [0.5, -0.5])


def test_extra_half_planes_scale_toward_zero():
    spec = RobotSpec("custom", 0.1, 0.2, 2.0, extra_matrix=((1.0, 0.1),), extra_bound=(0.2,))
    u = spec.action_to_input([1.0, 1.0])  # (0.2, 2.0) violates v + 0.1 w <= 0.2
    A, b = spec.input_set
    assert np.all(A @ u <= b + 1e-12)
    assert u[1] / u[0] == pytest.approx(10.0)  # same direction, only shrunk


@pytest.mark.parametrize("field", ["radius", "v_max", "w_max"])
def test_invalid_spec_names_the_field(field):
    kwargs = dict(name="x", radius=0.1, v_max=0.2, w_max=2.0)
    kwargs[field] = 0.0
    with pytest.raises(ValueError, match=field):
        RobotSpec(**kwargs)


@pytest.mark.parametrize(
    ("changes", "error", "message"),
    [
        (
            {"v_max": 1e6},
            ValueError,
            r"RobotSpec.v_max must be a real number in \(0.0, 10.0\], got 1000000.0",
        ),
        ({"radius": 5.0}, ValueError, r"RobotSpec.radius must be a real number in \(0.0, 2.0\]"),
        ({"w_max": 100.0}, ValueError, r"RobotSpec.w_max must be a real number in \(0.0, 20.0\]"),
        ({"radius": "0.1"}, TypeError, "RobotSpec.radius must be a real number in .*, got '0.1'"),
        ({"v_max": True}, TypeError, "RobotSpec.v_max must be a real number"),
        ({"w_max": float("nan")}, ValueError, "RobotSpec.w_max must be finite"),
        ({"v_min": "-0.1"}, TypeError, "RobotSpec.v_min must be a real number"),
        (
            {"v_min": -1.0},
            ValueError,
            r"RobotSpec.v_min must be a real number in \[-0.2, 0.0\], got -1.0",
        ),
        ({"name": 3}, TypeError, "RobotSpec.name must be a str"),
        (
            {"extra_matrix": ((1.0,),), "extra_bound": (0.1,)},
            ValueError,
            r"extra_matrix\[0\] must hold 2",
        ),
        ({"extra_matrix": ((1.0, 0.0),), "extra_bound": ()}, ValueError, "equal row counts"),
        ({"extra_matrix": 1.0}, TypeError, "RobotSpec.extra_matrix must be a sequence"),
        (
            {"extra_matrix": ((1.0, "a"),), "extra_bound": (0.1,)},
            TypeError,
            r"RobotSpec.extra_matrix\[0\]\[1\] must be a real number",
        ),
        (
            {"extra_matrix": ((1.0, 0.0),), "extra_bound": (-0.1,)},
            ValueError,
            r"RobotSpec.extra_bound\[0\] must be a real number >= 0",
        ),
    ],
)
def test_garbage_specs_are_refused_with_the_field_and_range(changes, error, message):
    kwargs = {**dict(name="x", radius=0.1, v_max=0.2, w_max=2.0), **changes}
    with pytest.raises(error, match=message):
        RobotSpec(**kwargs)


def test_presets_cannot_be_copied_with_absurd_speeds():
    import dataclasses

    with pytest.raises(ValueError, match=r"RobotSpec\.v_max"):
        dataclasses.replace(BURGER, v_max=1e6)
    numpy_values = RobotSpec("np", np.float32(0.1), np.int64(1), np.float64(2.0))
    assert type(numpy_values.radius) is float and numpy_values.v_max == 1.0
    rows = RobotSpec("rows", 0.1, 0.2, 2.0, extra_matrix=[[1, 0]], extra_bound=[np.float32(1)])
    assert rows.extra_matrix == ((1.0, 0.0),) and rows.extra_bound == (1.0,)
    assert type(rows.extra_bound[0]) is float and hash(rows)


@given(
    v=st.floats(-0.3, 0.3),
    w=st.floats(-3.0, 3.0),
    theta=st.floats(-np.pi, np.pi),
)
def test_unicycle_step_matches_fine_integration(v, w, theta):
    pose = np.array([0.3, -0.2, theta])
    exact = unicycle_step(pose, v, w, 0.1)
    fine = pose.copy()
    n = 2000
    for _ in range(n):  # midpoint rule, error O(dt^2)
        mid = fine[2] + 0.5 * w * 0.1 / n
        fine = fine + 0.1 / n * np.array([v * np.cos(mid), v * np.sin(mid), w])
    np.testing.assert_allclose(exact, fine, atol=1e-9)


def test_unicycle_step_is_continuous_at_zero_turn_rate():
    pose = np.array([0.0, 0.0, 0.4])
    a = unicycle_step(pose, 0.2, 0.0, 1.0)
    b = unicycle_step(pose, 0.2, 1e-8, 1.0)
    np.testing.assert_allclose(a, b, atol=1e-9)
