"""Detour planner: free rays only, the tangent toward the goal, hysteresis, blocked fans,
the configured barrier."""

from __future__ import annotations

import numpy as np
import pytest

from zcbf_gym.control.barriers import radial_barrier, radial_barrier_values
from zcbf_gym.control.detour import DetourPlanner

CLEARANCE, MARGIN = 0.155, 0.1
PILLAR = np.array([[1.0, 0.0, 0.3, 0.3, 0.0]])


def segment_h(start: np.ndarray, end: np.ndarray, ellipses: np.ndarray) -> np.ndarray:
    points = start + np.linspace(0.0, 1.0, 200)[:, None] * (end - start)
    return radial_barrier_values(points, ellipses, CLEARANCE)


def test_many_point_values_match_the_single_point_barrier() -> None:
    rng = np.random.default_rng(3)
    ellipses = np.column_stack(
        (rng.normal(size=(6, 2)), rng.uniform(0.05, 1.0, (6, 2)), rng.uniform(-2, 2, 6))
    )
    points = 2.0 * rng.normal(size=(9, 2))
    points[0] = ellipses[2, :2]  # the degenerate centre case
    values = radial_barrier_values(points, ellipses, 0.2)
    expected = np.array([radial_barrier(p, ellipses, 0.2).value for p in points])
    np.testing.assert_allclose(values, expected, rtol=0, atol=1e-12)


def test_free_space_goes_straight_at_the_goal() -> None:
    planner = DetourPlanner(reach=1.0)
    far = planner.plan(np.zeros(3), np.array([3.0, 4.0]), np.zeros((0, 5)), CLEARANCE, MARGIN)
    np.testing.assert_allclose(far.waypoint, [0.6, 0.8], atol=1e-12)
    assert far.direct
    far_pillar = PILLAR + np.array([5.0, 5.0, 0.0, 0.0, 0.0])
    near = planner.plan(np.zeros(3), np.array([0.3, 0.4]), far_pillar, CLEARANCE, MARGIN)
    np.testing.assert_allclose(near.waypoint, [0.3, 0.4], atol=1e-12)  # the goal itself


@pytest.mark.parametrize("heading", [0.2, -0.2])
def test_pillar_ahead_gives_the_free_tangent_on_the_heading_side(heading: float) -> None:
    # The robot sits on the pillar's buffer margin (h = c_k) with the goal straight behind it.
    distance = 0.3 + CLEARANCE + MARGIN
    pose = np.array([1.0 - distance, 0.0, heading])
    planner = DetourPlanner(reach=1.0)
    choice = planner.plan(pose, np.array([3.0, 0.0]), PILLAR, CLEARANCE, MARGIN)
    assert not choice.direct
    waypoint = choice.waypoint
    assert np.hypot(*(waypoint - pose[:2])) == pytest.approx(1.0)
    assert segment_h(pose[:2], waypoint, PILLAR).min() >= MARGIN - 1e-3
    assert np.sign(waypoint[1]) == np.sign(heading)  # no turn across the goal line
    # Close to the tangent: the free ray with the most progress (one fan step of 10 degrees).
    bearing = np.degrees(np.arctan2(waypoint[1] - pose[1], waypoint[0] - pose[0]))
    assert 60.0 <= abs(bearing) <= 100.0


def test_the_chosen_side_is_kept_against_a_small_opposite_bias() -> None:
    distance = 0.3 + CLEARANCE + MARGIN
    planner = DetourPlanner(reach=1.0)
    goal = np.array([3.0, 0.0])
    first = planner.plan(np.array([1 - distance, 0.0, 0.3]), goal, PILLAR, CLEARANCE, MARGIN)
    assert first.waypoint[1] > 0
    # Now heading slightly the other way: without memory the lower side would win.
    second = planner.plan(np.array([1 - distance, 0.0, -0.05]), goal, PILLAR, CLEARANCE, MARGIN)
    assert second.waypoint[1] > 0
    planner.reset()
    assert planner.previous is None
    fresh = planner.plan(np.array([1 - distance, 0.0, -0.05]), goal, PILLAR, CLEARANCE, MARGIN)
    assert fresh.waypoint[1] < 0


def test_enclosed_robot_gets_no_waypoint() -> None:
    angles = np.linspace(0.0, 2.0 * np.pi, 12, endpoint=False)
    ring = np.column_stack(
        (0.8 * np.cos(angles), 0.8 * np.sin(angles), np.full(12, 0.3), np.full(12, 0.1),
         angles + np.pi / 2)
    )  # fmt: skip
    choice = DetourPlanner().plan(np.zeros(3), np.array([3.0, 0.0]), ring, CLEARANCE, MARGIN)
    assert choice.waypoint is None and not choice.direct


def test_the_exact_barrier_blocks_a_ray_the_radial_one_lets_through() -> None:
    """A long thin wall seen obliquely: the radial distance over-estimates the clearance of
    the ray that passes its end, so the exact planner picks another one."""
    wall = np.array([[1.2, 0.6, 0.8, 0.05, 0.9]])
    pose, goal = np.array([0.0, 0.0, 0.0]), np.array([3.0, 0.0])
    exact, radial = (DetourPlanner(reach=1.0, n_directions=72, barrier=model)
                     for model in ("exact", "radial"))  # fmt: skip
    assert (exact.barrier.name, radial.barrier.name) == ("exact", "radial")

    def exact_h(waypoint: np.ndarray) -> np.ndarray:
        path = pose[:2] + np.linspace(0.0, 1.0, 200)[:, None] * (waypoint - pose[:2])
        return exact.barrier.values_at(path, wall, CLEARANCE)

    assert exact_h(exact.plan(pose, goal, wall, CLEARANCE, MARGIN).waypoint).min() >= MARGIN
    assert exact_h(radial.plan(pose, goal, wall, CLEARANCE, MARGIN).waypoint).min() < MARGIN


@pytest.mark.parametrize("model", ["radial", "exact"])
def test_skipping_the_tracks_out_of_reach_changes_no_answer(model: str) -> None:
    rng = np.random.default_rng(11)
    for _ in range(150):
        n = int(rng.integers(1, 25))
        ellipses = np.column_stack((rng.uniform(-3, 3, (n, 2)), rng.uniform(0.05, 0.8, (n, 2)),
                                    rng.uniform(-3, 3, n)))  # fmt: skip
        pose, goal = rng.uniform(-0.5, 0.5, 3), rng.uniform(-4, 4, 2)
        skipping, testing_all = DetourPlanner(barrier=model), DetourPlanner(barrier=model)
        testing_all._may_block = lambda position, e, reach, margin: np.ones(len(e), dtype=bool)
        first = skipping.plan(pose, goal, ellipses, CLEARANCE, MARGIN)
        second = testing_all.plan(pose, goal, ellipses, CLEARANCE, MARGIN)
        assert first.direct == second.direct
        assert (first.waypoint is None) == (second.waypoint is None)
        if first.waypoint is not None:
            np.testing.assert_array_equal(first.waypoint, second.waypoint)


def test_a_long_ellipse_whose_tip_reaches_the_rays_is_still_tested() -> None:
    # Centre 1.9 m away, but the major axis points at the robot: its tip is 1.1 m away.
    needle = np.array([[1.9, 0.0, 0.8, 0.05, 0.0]])
    planner = DetourPlanner(reach=1.0)
    mask = planner._may_block(np.zeros(2), needle, 1.0 + CLEARANCE, MARGIN)
    assert mask.all()
    assert not planner.plan(np.zeros(3), np.array([3.0, 0.0]), needle, CLEARANCE, MARGIN).direct
    far = needle + np.array([1.0, 0.0, 0.0, 0.0, 0.0])
    assert not planner._may_block(np.zeros(2), far, 1.0 + CLEARANCE, MARGIN).any()
