"""Property 2: inside the loop ``SafetyFilter.filter`` never raises on valid-typed inputs and
returns a finite input in the robot's set ``A u <= b``; property 5 for the whole filter.

The filter's own guards (``internal-error-brake``, ``perception-failed-brake``) turn an
unexpected exception into braking, which satisfies ``A u <= b`` but hides the bug: the
property also requires that neither guard fired.
"""

from __future__ import annotations

import numpy as np
from fuzz.profiles import fuzz_settings
from fuzz.strategies import scan_sequences
from hypothesis import given
from hypothesis import strategies as st

from zcbf_gym.common.robot_spec import TURTLEBOT3_BURGER, RobotSpec
from zcbf_gym.control.filter import SafetyFilter
from zcbf_gym.control.filter_diagnostics import (
    STATUS_INTERNAL_ERROR,
    STATUS_INVALID_TRACKS,
    STATUS_PERCEPTION_FAILED,
)

GUARDS = (STATUS_INTERNAL_ERROR, STATUS_PERCEPTION_FAILED, STATUS_INVALID_TRACKS)
# A robot with an extra half-plane (a combined wheel-speed limit) and v_min > -v_max.
WHEELS = RobotSpec(
    "wheels",
    0.2,
    1.0,
    3.0,
    v_min=-0.3,
    extra_matrix=((1.0, 0.5), (-1.0, 0.5)),
    extra_bound=(1.2, 1.2),
)
ROBOTS = {"burger": TURTLEBOT3_BURGER, "wheels": WHEELS}
METHOD_WEIGHTS = {"cbf-zone": 2.0, "cbf-all": 1.0, "none": 0.5, "mpc-zone": 0.3, "mpc-all": 0.3}
_FILTERS: dict[tuple[str, str], SafetyFilter] = {}


def shared_filter(robot: str, method: str) -> SafetyFilter:
    """One filter per robot and method for the module (the MPC compiles a solver)."""
    if (robot, method) not in _FILTERS:
        _FILTERS[robot, method] = SafetyFilter(ROBOTS[robot], method=method)
    return _FILTERS[robot, method]


inputs = st.tuples(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6)).map(np.array)
nominal = inputs | st.tuples(st.floats(-0.3, 0.3), st.floats(-3.0, 3.0)).map(np.array)
goals = st.none() | inputs


def run(safety: SafetyFilter, steps, u_noms, goal) -> list:
    safety.reset()
    return [
        safety.filter(u, step.scan, step.pose, step.time, goal)
        for step, u in zip(steps, u_noms, strict=False)
    ]


def admissible_inputs_test(method: str):
    """The property for one method, its own test (so hypothesis reports its statistics)."""

    @fuzz_settings(METHOD_WEIGHTS[method])
    @given(
        robot=st.sampled_from(sorted(ROBOTS)),
        steps=scan_sequences(max_steps=4, max_beams=1000),
        u_noms=st.lists(nominal, min_size=4, max_size=4),
        goal=goals,
    )
    def test(robot, steps, u_noms, goal) -> None:
        A, b = ROBOTS[robot].input_set
        for u, diagnostics in run(shared_filter(robot, method), steps, u_noms, goal):
            assert u.shape == (2,) and np.all(np.isfinite(u))
            assert np.all(A @ u <= b + 1e-9), (u, A @ u - b)
            assert diagnostics.status not in GUARDS, diagnostics.status

    return test


test_cbf_zone_returns_admissible_inputs = admissible_inputs_test("cbf-zone")
test_cbf_all_returns_admissible_inputs = admissible_inputs_test("cbf-all")
test_none_returns_admissible_inputs = admissible_inputs_test("none")
test_mpc_zone_returns_admissible_inputs = admissible_inputs_test("mpc-zone")
test_mpc_all_returns_admissible_inputs = admissible_inputs_test("mpc-all")


@fuzz_settings(1.0)
@given(
    steps=scan_sequences(max_steps=3, max_beams=1000),
    u_noms=st.lists(nominal, min_size=3, max_size=3),
    goal=goals,
)
def test_two_filters_replay_bit_identically(steps, u_noms, goal) -> None:
    # Two filters built once and reset per example: a reset filter equals a new one
    # (tests/control/test_filter_reset.py), and building one per example costs ~0.3 s.
    first = run(shared_filter("burger", "cbf-zone"), steps, u_noms, goal)
    if ("replay", "cbf-zone") not in _FILTERS:
        _FILTERS["replay", "cbf-zone"] = SafetyFilter(TURTLEBOT3_BURGER, method="cbf-zone")
    second = run(_FILTERS["replay", "cbf-zone"], steps, u_noms, goal)
    for (u, d), (u2, d2) in zip(first, second, strict=True):
        np.testing.assert_array_equal(u, u2)
        assert d.status == d2.status and d.mode == d2.mode
        np.testing.assert_array_equal(d.h, d2.h)
