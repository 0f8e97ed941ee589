"""Reproducibility of the SafetyFilter: reset equals new, and the time origin does not matter.

Open-loop replays of recorded closed-loop inputs (tests/support/filter_cases.py): a filter
that ran another episode and was reset must answer bit for bit as a new one (issue
"Hardening"), and stamps shifted by 1.7e9 s (ROS time) must give the answers of stamps that
start at 0 up to round-off (the filter works in time since the first scan; the stuck
detector's threshold rule itself is tested in test_zones.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from support.filter_cases import FilterInput, record_inputs

from zcbf_gym.common import ROBOT_PRESETS
from zcbf_gym.control.filter import FILTER_METHODS, SafetyFilter

ROBOT = ROBOT_PRESETS["turtlebot3_burger"]
STEPS = 45
ROS_EPOCH = 1.7e9  # [s], the order of today's ROS stamps


@pytest.fixture(scope="module")
def episodes() -> tuple[list[FilterInput], list[FilterInput]]:
    return record_inputs(seed=1, steps=STEPS), record_inputs(seed=2, steps=STEPS)


def replay(safety_filter: SafetyFilter, inputs: list[FilterInput], offset: float = 0.0):
    """Per step: the exact applied input, mode, status and barrier values."""
    out = []
    for step in inputs:
        u, d = safety_filter.filter(step.u_nom, step.scan, step.pose, step.time + offset,
                                    step.goal)  # fmt: skip
        out.append((u.tobytes(), d.mode, d.status, d.h.tobytes()))
    return out


def first_difference(a: list[tuple], b: list[tuple]) -> int | None:
    assert len(a) == len(b)
    return next((i for i, (x, y) in enumerate(zip(a, b, strict=True)) if x != y), None)


# The MPC methods' replays cost seconds; the wrapper test covers them in every run too.
SLOW_MPC = [m if not m.startswith("mpc") else pytest.param(m, marks=pytest.mark.slow)
            for m in FILTER_METHODS]  # fmt: skip


@pytest.mark.parametrize("method", SLOW_MPC)
def test_a_reset_filter_answers_as_a_new_one(episodes, method):
    episode_a, episode_b = episodes
    used = SafetyFilter(ROBOT, method=method)
    replay(used, episode_a)
    used.reset()
    after_reset = replay(used, episode_b)
    new = replay(SafetyFilter(ROBOT, method=method), episode_b)
    assert first_difference(after_reset, new) is None
    if method in ("cbf-zone", "mpc-zone", "mpc-all"):
        assert any(mode == "backup" for _, mode, _, _ in new)


@pytest.mark.parametrize("method", ["cbf-zone", pytest.param("mpc-zone", marks=pytest.mark.slow)])
def test_ros_stamps_of_a_simulated_episode_change_the_answers_by_round_off_only(episodes, method):
    inputs = episodes[1]  # stamps 0.1 k: at 1.7e9 s their differences are off by ~1e-7 s
    assert any(step.time > 3.0 for step in inputs)  # past the backup's engagement
    at_zero, at_ros = SafetyFilter(ROBOT, method=method), SafetyFilter(ROBOT, method=method)
    for step in inputs:
        u0, d0 = at_zero.filter(step.u_nom, step.scan, step.pose, step.time, step.goal)
        u1, d1 = at_ros.filter(step.u_nom, step.scan, step.pose, step.time + ROS_EPOCH,
                               step.goal)  # fmt: skip
        assert (d0.mode, d0.status) == (d1.mode, d1.status)
        np.testing.assert_allclose(u1, u0, rtol=0, atol=1e-6)
        np.testing.assert_allclose(d1.h, d0.h, rtol=0, atol=1e-9)
        assert d1.perception.time == pytest.approx(step.time, abs=1e-6)  # relative time
