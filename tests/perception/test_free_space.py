"""The free-space test (zcbf_gym.perception.free_space) and its compiled kernels."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.scan_cases import Box, Circle, ray_cast

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.perception import free_space
from zcbf_gym.perception.free_space import FreeSpaceConfig
from zcbf_gym.perception.kernels import free_space as kernels

ROOM = [
    Box(center=(0.0, 2.6), half_extents=(3.0, 0.1), angle=0.0),
    Box(center=(0.0, -2.6), half_extents=(3.0, 0.1), angle=0.0),
    Box(center=(2.9, 0.0), half_extents=(0.1, 2.6), angle=0.0),
    Box(center=(-2.9, 0.0), half_extents=(0.1, 2.6), angle=0.0),
]
CONFIG = FreeSpaceConfig()


def rays(scan: LaserScan, pose: tuple[float, float, float], motion=None) -> tuple:
    """``(points, rays, geometry, parameters)`` of a scan taken at ``pose``, with
    ``motion = (rates, first_offset, time_increment)`` or none."""
    points = scan.to_points(np.array(pose))
    packed = np.zeros(0) if motion is None else np.array([*motion[0], *motion[1:]])
    sweep = free_space.sweep_rays(
        scan.ranges,
        scan.range_min,
        scan.range_max,
        scan.angle_min,
        scan.angle_increment,
        np.array(pose),
        packed,
    )
    return (points, *sweep, CONFIG.parameters(scan.angle_increment))


def test_a_static_room_seen_from_two_poses_has_no_moved_point() -> None:
    obstacles = [*ROOM, Circle(center=(1.0, 0.5), radius=0.3), Box((-1.0, -1.0), (0.3, 0.2), 0.4)]
    rng = np.random.default_rng(0)
    before_pose, after_pose = (0.0, 0.0, 0.0), (0.4, -0.3, 0.5)
    before = rays(ray_cast(obstacles, before_pose, noise_std=0.01, rng=rng), before_pose)
    after = rays(ray_cast(obstacles, after_pose, noise_std=0.01, rng=rng), after_pose)
    judged, moved = free_space.see_through(after[0], *before[1:])
    assert judged.mean() > 0.9
    assert not moved.any()
    back_judged, vacated = free_space.see_through(before[0], *after[1:])
    assert back_judged.mean() > 0.9
    assert not vacated.any()


@pytest.mark.parametrize("shift", [(-0.3, 0.0), (0.0, 0.3), (0.3, 0.0)])
def test_a_moved_box_intrudes_or_vacates(shift: tuple[float, float]) -> None:
    # A box 2 m in front of the sensor moves towards it, sideways, or away by 0.3 m:
    # towards and sideways its new points stand where the old rays passed; away and
    # sideways the old points are where the new rays pass.
    pose = (0.0, 0.0, 0.0)
    box = Box(center=(2.0, 0.0), half_extents=(0.2, 0.3), angle=0.0)
    moved_box = Box(center=(2.0 + shift[0], shift[1]), half_extents=(0.2, 0.3), angle=0.0)
    before = rays(ray_cast([*ROOM, box], pose), pose)
    after = rays(ray_cast([*ROOM, moved_box], pose), pose)
    labels = np.hypot(after[0][:, 0] - moved_box.center[0], after[0][:, 1] - shift[1]) < 0.5
    labels = labels.astype(np.int64) - 1  # cluster 0: the box, -1: the room
    before_labels = np.zeros(before[0].shape[0], dtype=np.int64)  # one cluster: all
    counts = free_space.scan_evidence(after, before, (labels, 1, before_labels, 1))
    intruding, vacated = counts[1][0], int(counts[3][0])
    if shift[0] < 0.0:
        assert intruding >= 10 and vacated == 0
    elif shift[0] > 0.0:
        assert intruding == 0 and vacated >= 10
    else:
        assert intruding >= 3 and vacated >= 3
    # The room's points moved nowhere.
    _, moved = free_space.see_through(after[0][labels < 0], *before[1:])
    assert not moved.any()


def test_invalid_readings_block_except_no_return() -> None:
    # The reference's beams at bearing 0 read NaN (an error: blocks), +inf (no return:
    # free up to range_max) or -inf (too close: blocks); a point at 2 m there intrudes
    # only into the +inf ones.
    n = 360
    angles = -math.pi + 2.0 * math.pi / n * np.arange(n)
    query = np.array([[2.0, 0.0]])
    for reading, expect_free in [(np.nan, False), (np.inf, True), (-np.inf, False)]:
        ranges = np.full(n, 3.0)
        ranges[np.abs(angles) < 0.1] = reading
        scan = LaserScan(-math.pi, 2.0 * math.pi / n, 0.1, 3.5, ranges)
        reference = rays(scan, (0.0, 0.0, 0.0))
        judged, moved = free_space.see_through(query, *reference[1:])
        assert judged[0] and moved[0] == expect_free
    # Beyond range_max a "no return" says nothing about the point.
    judged, moved = free_space.see_through(np.array([[3.6, 0.0]]), *reference[1:])
    assert not moved[0]


def test_no_judgement_outside_the_reference_field_of_view() -> None:
    # A 180-degree scan facing +x: a point behind the sensor has no rays on either side.
    n = 181
    scan = LaserScan(-math.pi / 2, math.pi / (n - 1), 0.1, 5.0, np.full(n, 3.0))
    reference = rays(scan, (0.0, 0.0, 0.0))
    judged, _ = free_space.see_through(np.array([[-1.0, 0.0], [1.0, 0.0]]), *reference[1:])
    assert judged.tolist() == [False, True]


def test_the_window_wraps_at_pi() -> None:
    # Rays every degree all round; a point just across the cut at +-pi is judged with the
    # rays on both sides of it.
    scan = LaserScan(-math.pi, math.pi / 180, 0.1, 5.0, np.full(360, 3.0))
    reference = rays(scan, (0.0, 0.0, 0.0))
    query = 2.0 * np.array([[math.cos(math.pi - 1e-4), math.sin(math.pi - 1e-4)]])
    judged, moved = free_space.see_through(query, *reference[1:])
    assert judged[0] and moved[0]


def test_margin_grows_with_range() -> None:
    config = FreeSpaceConfig(
        margin=0.03, noise_sigmas=2.0, range_noise_std=0.01, range_noise_per_metre=0.035
    )
    np.testing.assert_allclose(config.range_margin(np.array([0.0, 2.0])), [0.05, 0.19])


def test_cut_chunks_marks_the_pieces_of_split_clusters() -> None:
    dbscan = np.array([0, 0, 0, 0, -1, 1, 1, 2])
    chunks = np.array([0, 0, 1, 1, -1, 2, 2, 3])
    assert free_space.cut_chunks(chunks, 4, dbscan).tolist() == [True, True, False, False]
    assert free_space.cut_chunks(np.zeros(0, dtype=np.int64), 0, np.zeros(0)).shape == (0,)


@pytest.mark.parametrize(
    ("field", "value", "error"),
    [
        ("lag", 0.0, ValueError),
        ("veto_lag", 0.1, ValueError),
        ("max_lag", 0.5, ValueError),
        ("min_fraction", 1.5, ValueError),
        ("min_points", 0, ValueError),
        ("min_points", 2.5, TypeError),
        ("margin", -0.1, ValueError),
        ("veto", "yes", TypeError),
    ],
)
def test_config_refuses_bad_values_naming_the_field(field: str, value: object, error) -> None:
    with pytest.raises(error, match=field):
        FreeSpaceConfig(**{field: value})


def random_scans(seed: int) -> tuple[tuple, tuple, tuple]:
    """Two noisy scans of a random scene from poses 0.1 s apart on a turning, driving
    sensor (skewed sweeps), one circle moved by 0.4 m in between, random cluster labels."""
    rng = np.random.default_rng(seed)
    circles = [Circle(tuple(rng.uniform(-2.0, 2.0, 2)), rng.uniform(0.05, 0.4)) for _ in range(5)]
    mover = Circle((circles[0].center[0] + 0.4, circles[0].center[1]), circles[0].radius)
    scenes = [[*ROOM, *circles], [*ROOM, mover, *circles[1:]]]
    poses = [(0.0, 0.0, 0.0), (*rng.uniform(-0.3, 0.3, 2), rng.uniform(-0.5, 0.5))]
    rates = np.array([*rng.uniform(-1.0, 1.0, 2), rng.uniform(-2.0, 2.0)])
    scans = [
        ray_cast(scene, pose, noise_std=0.02, rng=rng)
        for scene, pose in zip(scenes, poses, strict=True)
    ]
    motion = (rates, -0.1, 0.1 / 360)
    current, reference = (rays(scan, pose, motion) for scan, pose in zip(scans, poses, strict=True))
    labels = (
        rng.integers(-1, 6, current[0].shape[0]),
        6,
        rng.integers(-1, 4, reference[0].shape[0]),
        4,
    )
    return current, reference, labels


@pytest.mark.parametrize("seed", range(5))
def test_kernels_equal_the_numpy_reference(seed: int) -> None:
    current, reference, labels = random_scans(seed)
    np.testing.assert_array_equal(
        kernels.see_through(current[0], *reference[1:]),
        free_space.see_through(current[0], *reference[1:]),
    )
    compiled = kernels.scan_evidence(*current, *reference, *labels)
    for got, expected in zip(
        compiled, free_space.scan_evidence(current, reference, labels), strict=True
    ):
        np.testing.assert_array_equal(got, expected)


def test_the_kernel_comparison_sees_moved_points() -> None:
    # Not a vacuous equality: over the seeds the moved circle gives both kinds of flags.
    intruding = vacated = 0
    for seed in range(5):
        current, reference, labels = random_scans(seed)
        counts = kernels.scan_evidence(*current, *reference, *labels)
        intruding, vacated = intruding + counts[1].sum(), vacated + counts[3].sum()
    assert intruding > 0 and vacated > 0


def test_a_skewed_sweep_puts_each_ray_at_its_own_instant() -> None:
    # A sensor turning at 2 rad/s over a 0.2 s sweep: beam i leaves 0.4 i / n rad later.
    n = 360
    rays_, geometry = free_space.sweep_rays(
        np.full(n, 2.0),
        0.1,
        3.5,
        -math.pi,
        2.0 * math.pi / n,
        np.array([1.0, 2.0, 0.5]),
        np.array([1.0, 0.0, 2.0, -0.2, 0.2 / n]),
    )
    np.testing.assert_allclose(geometry[:2], [-math.pi + 0.5 - 0.4, 2.0 * math.pi / n + 0.4 / n])
    np.testing.assert_allclose(geometry[2:], [0.8, 2.0, 0.2 / n, 0.0])
    assert rays_.tolist() == [2.0] * n


@pytest.mark.parametrize(
    ("increment", "motion"),
    [
        (1e-12, None),  # 4000 beams one way: every window holds them all
        (10.0, None),  # a sweep of 6 turns: its rays meet again
        (0.01, (np.array([0.0, 0.0, -1.0]), 0.0, 0.01)),  # the turn cancels the increment
    ],
)
def test_degenerate_sweeps_judge_nothing_in_bounded_time(increment, motion) -> None:
    n = 4000
    scan = LaserScan(0.0, increment, 0.1, 5.0, np.full(n, 3.0))
    reference = rays(scan, (0.0, 0.0, 0.0), motion)
    query = np.random.default_rng(0).uniform(-2.0, 2.0, (n, 2))
    for see_through in (free_space.see_through, kernels.see_through):
        judged, moved = see_through(query, *reference[1:])
        assert not judged.any() and not moved.any()


@pytest.mark.parametrize("moving", [False, True])
def test_sweep_rays_kernel_equals_the_reference(moving: bool) -> None:
    rng = np.random.default_rng(3)
    ranges = rng.uniform(0.0, 4.0, 500)
    ranges[::7], ranges[::11], ranges[::13] = np.nan, np.inf, -np.inf
    pose = np.array([0.3, -1.2, 2.9])
    rates = np.array([0.8, -0.3, 1.7])
    motion = np.array([*rates, -0.099, 0.1 / 500]) if moving else np.zeros(0)
    expected = free_space.sweep_rays(ranges, 0.1, 3.5, -2.0, 0.008, pose, motion)
    got = kernels.sweep_rays(ranges, 0.1, 3.5, -2.0, 0.008, pose, motion)
    for a, b in zip(got, expected, strict=True):
        np.testing.assert_array_equal(a, b)
    assert set(np.unique(expected[0][np.isnan(ranges) | (ranges < 0.1)])) == {0.0}
    assert set(np.unique(expected[0][ranges > 3.5])) == {3.5}
