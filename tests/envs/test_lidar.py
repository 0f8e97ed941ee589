"""Tests for zcbf_gym.envs.lidar: config, analytic scans, the pymunk oracle, noise model."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from support.world_cases import grid_scenario

from zcbf_gym.common import ROBOT_PRESETS, RobotSpec
from zcbf_gym.envs.lidar import Lidar, LidarConfig, PymunkLidar, make_lidar
from zcbf_gym.envs.scenario import Arena, Box, Circle, Obstacle, Polygon, Scenario
from zcbf_gym.envs.world import World

BURGER = ROBOT_PRESETS["turtlebot3_burger"]
TINY = RobotSpec("tiny", radius=0.01, v_max=1.0, w_max=1.0)


def world_with(obstacles=(), arena=(0.0, 0.0, 4.0, 4.0), start=(2.0, 2.0, 0.0), robot=TINY):
    scenario = Scenario(
        Arena(*arena),
        tuple(obstacles),
        start,
        ((arena[2] - 0.3, arena[3] - 0.3),),
        robot_radius=robot.radius,
        clearance_margin=0.0,
    )
    return World(scenario, robot, np.random.default_rng(0))


def both(
    config: LidarConfig, world: World, *, skip_first: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """The default (numba) scan and pymunk's; the numpy reference must agree (from beam 1
    on with ``skip_first``: a beam exactly through a corner hits or misses by rounding)."""
    ours = Lidar(config, world).scan().ranges
    first = 1 if skip_first else 0
    assert_scans_agree(ours[first:], numpy_scan(config, world)[first:])
    return ours, PymunkLidar(config, world).scan().ranges


def numpy_scan(config: LidarConfig, world: World) -> np.ndarray:
    return Lidar(replace(config, backend="numpy"), world).scan().ranges


def assert_scans_agree(ours: np.ndarray, oracle: np.ndarray, atol: float = 1e-9) -> None:
    np.testing.assert_array_equal(np.isposinf(ours), np.isposinf(oracle))
    np.testing.assert_array_equal(np.isneginf(ours), np.isneginf(oracle))
    finite = np.isfinite(oracle)
    np.testing.assert_allclose(ours[finite], oracle[finite], rtol=0, atol=atol)


# ---------------------------------------------------------------- config
def test_default_config_is_lds01() -> None:
    cfg = LidarConfig()
    assert cfg.num_beams == 360 and cfg.angle_min == 0.0 and cfg.full_circle
    assert cfg.angle_increment == pytest.approx(math.radians(1.0))
    assert (cfg.range_min, cfg.range_max, cfg.noise_std, cfg.dropout_prob) == (0.12, 3.5, 0, 0)
    assert cfg.angles[-1] == pytest.approx(2 * math.pi - math.radians(1.0))


def test_partial_fov_spans_both_edges() -> None:
    cfg = LidarConfig(num_beams=181, fov=math.pi)
    assert cfg.angle_min == pytest.approx(-math.pi / 2)
    assert cfg.angles[-1] == pytest.approx(math.pi / 2)
    cw = LidarConfig(num_beams=181, fov=math.pi, clockwise=True)
    assert cw.angle_increment < 0
    assert cw.angle_min == pytest.approx(math.pi / 2) and cw.angles[-1] == pytest.approx(
        -math.pi / 2
    )
    assert LidarConfig(num_beams=1, fov=1.0).angle_increment == 1.0


@pytest.mark.parametrize(
    ("kwargs", "error", "field"),
    [
        ({"num_beams": 0}, ValueError, "num_beams"),
        ({"num_beams": 3.0}, TypeError, "num_beams"),
        ({"fov": 0.0}, ValueError, "fov"),
        ({"fov": 7.0}, ValueError, "fov"),
        ({"range_min": -0.1}, ValueError, "range_min"),
        ({"range_max": 0.1}, ValueError, "range_max"),
        ({"noise_std": -1.0}, ValueError, "noise_std"),
        ({"dropout_prob": 1.5}, ValueError, "dropout_prob"),
        ({"range_max": math.inf}, ValueError, "range_max"),
        ({"angle_min": math.nan}, ValueError, "angle_min"),
        ({"clockwise": 1}, TypeError, "clockwise"),
    ],
)
def test_config_validation(kwargs, error, field) -> None:
    with pytest.raises(error, match=field):
        LidarConfig(**kwargs)


# ---------------------------------------------------------------- analytic scans
def wall_distances(x: float, y: float, angles: np.ndarray, box) -> np.ndarray:
    x0, y0, x1, y1 = box
    dx, dy = np.cos(angles), np.sin(angles)
    with np.errstate(divide="ignore"):
        tx = np.where(dx > 0, (x1 - x) / dx, np.where(dx < 0, (x0 - x) / dx, np.inf))
        ty = np.where(dy > 0, (y1 - y) / dy, np.where(dy < 0, (y0 - y) / dy, np.inf))
    return np.minimum(tx, ty)


@pytest.mark.parametrize("lidar_type", [Lidar, PymunkLidar])
def test_empty_arena_matches_analytic_walls(lidar_type) -> None:
    world = world_with(start=(1.3, 2.2, 0.4))
    cfg = LidarConfig(range_max=10.0)
    scan = lidar_type(cfg, world).scan()
    expected = wall_distances(1.3, 2.2, cfg.angles + 0.4, (0, 0, 4, 4))
    np.testing.assert_allclose(scan.ranges, expected, rtol=0, atol=1e-12)
    assert scan.angle_min == cfg.angle_min and scan.angle_increment == cfg.angle_increment
    assert scan.range_min == cfg.range_min and scan.range_max == cfg.range_max


def test_circle_hit_is_analytic_and_out_of_range_is_inf() -> None:
    world = world_with([Obstacle(Circle(0.5), (2.5, 2.0))], start=(1.0, 2.0, 0.0))
    cfg = LidarConfig(num_beams=8, range_max=1.2)
    for ranges in both(cfg, world):
        assert ranges[0] == pytest.approx(1.5 - 0.5, abs=1e-12)  # front: the circle
        # Left, back, right walls are 2.0, 1.0, 2.0 m away; 2.0 > range_max reads inf.
        assert ranges[2] == math.inf and ranges[6] == math.inf
        assert ranges[4] == pytest.approx(1.0, abs=1e-12)


def test_beams_ending_just_before_or_past_range_max() -> None:
    for gap, hit in [(-1e-7, True), (1e-7, False)]:
        # The circle's near side is at range_max + gap from the sensor.
        world = world_with(
            [Obstacle(Circle(0.2), (2.0 + 3.5 + gap + 0.2, 2.0))], arena=(0, 0, 9, 4)
        )
        for ranges in both(LidarConfig(num_beams=4), world):
            assert math.isfinite(ranges[0]) == hit
            if hit:
                assert ranges[0] == pytest.approx(3.5 + gap, abs=1e-12)


def test_range_min_reads_minus_inf() -> None:
    world = world_with([Obstacle(Circle(0.2), (2.3, 2.0))], start=(2.0, 2.0, 0.0))
    for ranges in both(LidarConfig(num_beams=4), world):
        assert ranges[0] == -math.inf  # hit at 0.1 m < range_min 0.12 m
        assert ranges[2] == pytest.approx(2.0, abs=1e-12)


@pytest.mark.parametrize(
    "shape", [Circle(0.3), Box(0.5, 0.4), Polygon(((0, -0.3), (0.4, 0), (0, 0.3)))]
)
def test_sensor_inside_an_obstacle_reads_zero(shape) -> None:
    world = world_with([Obstacle(shape, (3.0, 2.0))], start=(1.0, 2.0, 0.0))
    world.teleport_robot((3.05, 2.0, 0.3))
    for config in (LidarConfig(num_beams=16), LidarConfig(num_beams=16, range_min=0.0)):
        ours, oracle = both(config, world)
        expected = 0.0 if config.range_min == 0.0 else -math.inf
        np.testing.assert_array_equal(ours, expected)
        np.testing.assert_array_equal(oracle, expected)


def test_robot_ignores_its_own_disc() -> None:
    world = world_with(robot=BURGER, start=(2.0, 2.0, 0.0))
    for ranges in both(LidarConfig(), world):
        assert np.all(ranges >= 2.0 - 1e-12)


# ---------------------------------------------------------------- grazing
@pytest.mark.parametrize("shift", [0.0, 1e-9, -1e-9])
def test_beam_grazing_a_silhouette_corner(shift: float) -> None:
    # Box [4, 5] x [2 + shift, 3 + shift]: its bottom-left corner lies on beam 0 (+x).
    box = Obstacle(Box(1.0, 1.0), (4.5, 2.5 + shift))
    world = world_with([box], arena=(0, 0, 8, 4), start=(2.0, 2.0, 0.0))
    for ranges in both(LidarConfig(num_beams=4), world):
        if shift <= 0.0:
            assert ranges[0] == pytest.approx(2.0, abs=1e-12)  # the corner (or the face)
        else:
            assert ranges[0] == math.inf  # passes under the corner; wall at 6 m > 3.5 m


def test_beam_through_a_corner_facing_the_sensor() -> None:
    diamond = Polygon(((0.0, -0.5), (0.5, 0.0), (0.0, 0.5), (-0.5, 0.0)))
    world = world_with([Obstacle(diamond, (3.5, 2.0))], start=(1.0, 2.0, 0.0))
    for ranges in both(LidarConfig(num_beams=4), world):
        assert ranges[0] == pytest.approx(2.0, abs=1e-12)  # the vertex at (3.0, 2.0)


def test_beams_graze_rotated_corners_like_pymunk() -> None:
    # Beam 0 aimed at the corners of rotated shapes, exactly and 1e-10 rad to either side.
    box = Obstacle(Box(0.6, 0.4), (3.0, 2.6), angle=0.7)
    tri = Obstacle(Polygon(((0.0, 0.0), (0.5, 0.1), (0.1, 0.4))), (1.2, 3.0), angle=-0.4)
    world = world_with([box, tri], start=(1.5, 1.5, 0.0))
    corners = np.vstack(world.obstacle_outlines())
    for corner in corners:
        corner_range = math.dist(corner, (1.5, 1.5))
        for epsilon in (0.0, 1e-10, -1e-10):
            bearing = math.atan2(corner[1] - 1.5, corner[0] - 1.5) + epsilon
            world.teleport_robot((1.5, 1.5, bearing))
            ours, oracle = both(LidarConfig(num_beams=90), world, skip_first=epsilon == 0.0)
            if epsilon == 0.0:
                # Exactly through a silhouette corner, rounding decides hit or miss (in
                # either implementation); a hit must be at the corner.
                hits = [abs(r - corner_range) < 1e-9 for r in (ours[0], oracle[0])]
                assert abs(ours[0] - oracle[0]) < 1e-9 or any(hits), (ours[0], oracle[0])
                ours, oracle = ours[1:], oracle[1:]
            assert_scans_agree(ours, oracle)


# ---------------------------------------------------------------- oracle agreement
def random_free_pose(world: World, rng: np.random.Generator) -> tuple[float, float, float]:
    a = world.scenario.arena
    return (
        float(rng.uniform(a.x_min + 0.2, a.x_max - 0.2)),
        float(rng.uniform(a.y_min + 0.2, a.y_max - 0.2)),
        float(rng.uniform(-4.0, 4.0)),
    )


@pytest.mark.parametrize(
    "config",
    [
        LidarConfig(),
        LidarConfig(num_beams=181, fov=math.radians(270.0), range_max=6.0),
        LidarConfig(num_beams=64, fov=math.pi, clockwise=True, range_min=0.0),
        LidarConfig(num_beams=100, angle_min=-1.0, range_max=12.0),
    ],
    ids=["lds01", "fov270", "clockwise", "offset"],
)
def test_agrees_with_pymunk_on_random_worlds_and_poses(config: LidarConfig) -> None:
    compare_on_random_worlds(config, seeds=12, steps=15, teleport_every=3, rng_offset=1000)


def compare_on_random_worlds(
    config: LidarConfig, seeds: int, steps: int, teleport_every: int, rng_offset: int
) -> None:
    """Both ray casters on ``seeds`` random worlds while obstacles move and the robot jumps
    to random poses (anywhere, even inside an obstacle) every ``teleport_every`` steps."""
    for seed in range(seeds):
        world = World(grid_scenario(seed, moving=8), BURGER, np.random.default_rng(seed))
        lidar, oracle = Lidar(config, world), PymunkLidar(config, world)
        reference = Lidar(replace(config, backend="numpy"), world)
        rng = np.random.default_rng(rng_offset + seed)
        for step in range(steps):
            world.step(rng.uniform([-0.2, -2.0], [0.5, 2.0]))  # obstacles move
            if step % teleport_every == 0:
                world.teleport_robot(random_free_pose(world, rng))
            ours = lidar.scan().ranges
            assert_scans_agree(ours, oracle.scan().ranges)
            assert_scans_agree(ours, reference.scan().ranges)


def test_sees_moving_obstacles_where_they_are() -> None:
    world = World(grid_scenario(4, moving=12), BURGER, np.random.default_rng(4))
    lidar = Lidar(LidarConfig(range_max=30.0), world)
    before = lidar.scan().ranges.copy()
    for _ in range(20):
        world.step(np.zeros(2))
    after = lidar.scan()
    assert not np.allclose(before, after.ranges)
    assert_scans_agree(after.ranges, PymunkLidar(LidarConfig(range_max=30.0), world).scan().ranges)


# ---------------------------------------------------------------- noise model
def boxed_world() -> World:
    # Every beam hits a wall between 0.5 and ~1.1 m: far from both range limits.
    return world_with(arena=(0.0, 0.0, 1.6, 1.6), start=(0.8, 0.8, 0.3))


def test_gaussian_noise_statistics() -> None:
    world = boxed_world()
    truth = Lidar(LidarConfig(), world).scan().ranges
    noisy_lidar = Lidar(LidarConfig(noise_std=0.01), world)
    rng = np.random.default_rng(5)
    residuals = np.concatenate([noisy_lidar.scan(rng).ranges - truth for _ in range(200)])
    n = residuals.size
    assert abs(residuals.mean()) < 4 * 0.01 / math.sqrt(n)
    assert residuals.std() == pytest.approx(0.01, rel=0.02)
    # Independent across beams.
    lag = np.corrcoef(residuals[:-1], residuals[1:])[0, 1]
    assert abs(lag) < 4 / math.sqrt(n)


def test_noise_is_clipped_to_the_range_limits() -> None:
    world = boxed_world()
    scan = Lidar(LidarConfig(noise_std=0.1, range_max=1.0), world).scan(np.random.default_rng(0))
    finite = scan.ranges[np.isfinite(scan.ranges)]
    assert finite.size > 0
    assert finite.min() >= 0.12 and finite.max() <= 1.0


def test_dropout_statistics_and_reproducibility() -> None:
    world = boxed_world()
    lidar = Lidar(LidarConfig(dropout_prob=0.1), world)
    rng = np.random.default_rng(6)
    scans = np.array([lidar.scan(rng).ranges for _ in range(100)])
    dropped = np.isnan(scans).mean()
    sigma = math.sqrt(0.1 * 0.9 / scans.size)
    assert abs(dropped - 0.1) < 4 * sigma
    assert not np.isnan(scans).all(axis=0).any()  # per beam, not per scan
    a = lidar.scan(np.random.default_rng(3)).ranges
    b = lidar.scan(np.random.default_rng(3)).ranges
    np.testing.assert_array_equal(a, b)


def test_noise_free_scan_leaves_rng_untouched_and_noise_needs_rng() -> None:
    world = boxed_world()
    rng = np.random.default_rng(7)
    state = rng.bit_generator.state
    Lidar(LidarConfig(), world).scan(rng)
    assert rng.bit_generator.state == state
    with pytest.raises(ValueError, match="rng"):
        Lidar(LidarConfig(noise_std=0.01), world).scan(None)


def test_scan_is_a_fresh_value() -> None:
    world = boxed_world()
    lidar = Lidar(LidarConfig(), world)
    first = lidar.scan()
    kept = first.ranges.copy()
    world.teleport_robot((0.5, 0.5, 0.0))
    lidar.scan()
    np.testing.assert_array_equal(first.ranges, kept)
    with pytest.raises(TypeError, match="LidarConfig"):
        Lidar({"num_beams": 3}, world)  # type: ignore[arg-type]


def test_backend_selects_the_implementation_and_rejects_unknown_names():
    world = World(grid_scenario(3), BURGER, np.random.default_rng(4))
    fast = make_lidar(LidarConfig(), world)
    reference = make_lidar(LidarConfig(backend="numpy"), world)
    slow = make_lidar(LidarConfig(backend="pymunk"), world)
    assert LidarConfig().backend == "numba"
    assert isinstance(fast, Lidar) and isinstance(reference, Lidar)
    assert isinstance(slow, PymunkLidar)
    np.testing.assert_allclose(fast.scan().ranges, slow.scan().ranges, atol=1e-9)
    np.testing.assert_allclose(fast.scan().ranges, reference.scan().ranges, atol=1e-9)
    with pytest.raises(ValueError, match="backend"):
        LidarConfig(backend="vectorized")  # the numpy reference's old name
    with pytest.raises(ValueError, match="backend"):
        LidarConfig(backend="gpu")


# ---------------------------------------------------------------- angular culling edge cases
@pytest.mark.parametrize(
    "config",
    [
        LidarConfig(num_beams=1080),
        LidarConfig(num_beams=1),
        LidarConfig(num_beams=1, fov=1.0),
        LidarConfig(num_beams=3, clockwise=True),
        LidarConfig(num_beams=1080, fov=math.radians(300.0), clockwise=True, range_max=8.0),
    ],
    ids=["1080", "one", "one-partial", "three-cw", "1080-cw-fov300"],
)
def test_agrees_with_pymunk_for_many_and_few_beams(config: LidarConfig) -> None:
    compare_on_random_worlds(config, seeds=4, steps=10, teleport_every=1, rng_offset=2000)


@pytest.mark.parametrize("clockwise", [False, True])
@pytest.mark.parametrize("fov", [2 * math.pi, math.radians(200.0)])
def test_obstacles_straddling_the_first_beam(clockwise: bool, fov: float) -> None:
    # Each shape's centre sits on the first beam's bearing, so its beam interval wraps
    # through beam 0 (full circle) or is cut by the edge of the field of view.
    shapes = [Circle(0.3), Box(0.5, 0.3), Polygon(((0, -0.3), (0.4, 0), (0, 0.3)))]
    config = LidarConfig(num_beams=360, fov=fov, clockwise=clockwise)
    for shape in shapes:
        world = world_with([Obstacle(shape, (3.0, 2.0), angle=0.3)], start=(1.5, 2.0, 0.0))
        for offset in (0.0, 1e-9, -1e-9, 0.5 * config.angle_increment):
            world.teleport_robot((1.5, 2.0, -config.angle_min + offset))
            ours, oracle = both(config, world)
            assert np.isfinite(ours[0]) or np.isfinite(ours[-1])
            assert_scans_agree(ours, oracle)


@pytest.mark.parametrize("gap", [1e-6, 1e-10, 1e-13])
def test_sensor_adjacent_to_walls_and_corners(gap: float) -> None:
    diamond = Polygon(((0.0, -0.5), (0.5, 0.0), (0.0, 0.5), (-0.5, 0.0)))
    world = world_with([Obstacle(diamond, (2.0, 2.0))], start=(1.0, 1.0, 0.0))
    poses = [
        (gap, 1.3, 0.2),  # next to the left wall
        (gap, gap, 0.7),  # in the arena's corner
        (4.0 - gap, 4.0 - gap, -2.0),
        (1.5 - gap, 2.0, 0.1),  # next to the diamond's left vertex
        (2.0, 2.5 + gap, 1.0),  # above its top vertex
        (2.25 + gap, 2.25 + gap, 0.0),  # next to the middle of an edge
    ]
    for config in (LidarConfig(range_min=0.0), LidarConfig(num_beams=100, fov=math.pi)):
        for pose in poses:
            world.teleport_robot(pose)
            assert_scans_agree(*both(config, world))
