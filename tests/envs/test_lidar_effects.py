"""Tests for zcbf_gym.envs.lidar_effects: mount, scan skew, range noise, mixed pixels,
and the per-beam-origin kernels against their numpy references."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from support.world_cases import grid_scenario

from zcbf_gym.common import ROBOT_PRESETS, RobotSpec
from zcbf_gym.envs.lidar import Lidar, LidarConfig, PymunkLidar
from zcbf_gym.envs.lidar_effects import cast_rays_from_numpy, sweep_poses_numpy
from zcbf_gym.envs.lidar_kernels import cast_rays_from, sweep_poses
from zcbf_gym.envs.scenario import Arena, Bounce, Box, Circle, Obstacle, Scenario
from zcbf_gym.envs.sensor_presets import LIDAR_PRESETS
from zcbf_gym.envs.world import World

TINY = RobotSpec("tiny", radius=0.01, v_max=1.0, w_max=3.0)
BURGER = ROBOT_PRESETS["turtlebot3_burger"]


def world_with(obstacles=(), start=(2.0, 2.0, 0.0), arena=(0.0, 0.0, 4.0, 4.0)) -> World:
    scenario = Scenario(
        Arena(*arena),
        tuple(obstacles),
        start,
        ((arena[2] - 0.3, arena[3] - 0.3),),
        robot_radius=TINY.radius,
        clearance_margin=0.0,
    )
    return World(scenario, TINY, np.random.default_rng(0))


def assert_scans_agree(ours: np.ndarray, other: np.ndarray, atol: float = 1e-9) -> None:
    np.testing.assert_array_equal(np.isposinf(ours), np.isposinf(other))
    np.testing.assert_array_equal(np.isneginf(ours), np.isneginf(other))
    finite = np.isfinite(other)
    np.testing.assert_allclose(ours[finite], other[finite], rtol=0, atol=atol)


# ---------------------------------------------------------------- config
@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"noise_per_metre": -0.1}, "noise_per_metre"),
        ({"mixed_pixel_prob": 1.5}, "mixed_pixel_prob"),
        ({"mixed_pixel_jump": 0.0}, "mixed_pixel_jump"),
        ({"time_increment": -1e-3}, "time_increment"),
        ({"time_increment": 1e-3, "scan_time": 0.1}, "scan_time"),  # 359 ms > 100 ms
        ({"mount": (0.0, 0.0)}, "mount"),
        ({"mount": (0.0, math.inf, 0.0)}, "mount"),
        ({"time_increment": 1e-4, "backend": "pymunk"}, "time_increment"),
    ],
)
def test_effect_fields_are_validated(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        LidarConfig(**kwargs)


def test_mount_must_be_a_triple() -> None:
    with pytest.raises(TypeError, match="mount"):
        LidarConfig(mount=0.1)
    assert LidarConfig(mount=[0.1, 0, np.float64(0.2)]).mount == (0.1, 0.0, 0.2)


def test_defaults_are_the_ideal_sensor() -> None:
    cfg = LidarConfig()
    assert (cfg.noise_per_metre, cfg.mixed_pixel_prob, cfg.time_increment) == (0, 0, 0)
    assert cfg.mount == (0.0, 0.0, 0.0) and cfg.scan_time == 0.0


# ---------------------------------------------------------------- mount
@pytest.mark.parametrize("backend", ["numba", "numpy", "pymunk"])
def test_mounted_scan_is_the_unmounted_scan_from_the_composed_pose(backend: str) -> None:
    obstacles = [Obstacle(Box(0.6, 0.4), (3.0, 2.5)), Obstacle(Box(0.3, 0.3), (1.0, 1.0))]
    robot_pose, mount = (2.0, 2.0, 0.7), (0.15, -0.05, 0.4)
    mounted = Lidar if backend != "pymunk" else PymunkLidar
    world = world_with(obstacles, start=robot_pose)
    cfg = LidarConfig(num_beams=270, fov=math.radians(270), backend=backend)
    scan = mounted(replace(cfg, mount=mount), world).scan()
    c, s = math.cos(robot_pose[2]), math.sin(robot_pose[2])
    composed = (
        robot_pose[0] + c * mount[0] - s * mount[1],
        robot_pose[1] + s * mount[0] + c * mount[1],
        robot_pose[2] + mount[2],
    )
    world.teleport_robot(composed)
    np.testing.assert_array_equal(scan.ranges, mounted(cfg, world).scan().ranges)


# ---------------------------------------------------------------- skew
def test_turning_robot_sees_a_wall_displaced_as_predicted() -> None:
    """Turning at w in place, beam i is taken (n - 1 - i) dt before now, when the heading
    was w (n - 1 - i) dt smaller: its range to the wall x = 4 is (4 - x) / cos(bearing)."""
    w, dt, n = 2.0, 5e-4, 360
    world = world_with(start=(2.0, 2.0, 0.3))
    lidar = Lidar(LidarConfig(num_beams=n, range_max=10.0, time_increment=dt), world)
    for _ in range(3):  # three periods of 0.1 s: the sweep (0.18 s) spans two of them
        world.step(np.array([0.0, w]))
        lidar.record_motion(np.array([0.0, w]))
    ranges = lidar.scan().ranges
    heading = world.robot_heading_unwrapped - w * dt * np.arange(n - 1, -1, -1.0)
    bearing = heading + lidar.config.angles
    east = np.cos(bearing) > 0.8  # beams that meet the wall x = 4 first
    np.testing.assert_allclose(ranges[east], 2.0 / np.cos(bearing[east]), rtol=0, atol=1e-9)
    unskewed = Lidar(LidarConfig(num_beams=n, range_max=10.0), world).scan().ranges
    assert np.abs(ranges[east] - unskewed[east]).max() > 0.1  # the skew is visible


def test_driving_robot_sweep_starts_behind_it() -> None:
    """Driving at v along x, beam i was taken where the robot was v (n - 1 - i) dt back."""
    v, dt, n = 1.0, 5e-4, 360
    world = world_with(start=(1.0, 2.0, 0.0), arena=(0.0, 0.0, 6.0, 4.0))
    for backend in ("numba", "numpy"):
        world.teleport_robot((1.0, 2.0, 0.0))
        cfg = LidarConfig(num_beams=n, range_max=10.0, time_increment=dt, backend=backend)
        lidar = Lidar(cfg, world)
        for _ in range(2):
            world.step(np.array([v, 0.0]))
            lidar.record_motion(np.array([v, 0.0]))
        ranges = lidar.scan().ranges
        x = world.robot_pose[0] - v * dt * np.arange(n - 1, -1, -1.0)
        ahead = np.cos(lidar.config.angles) > 0.95  # the east wall, not the others
        expected = (6.0 - x[ahead]) / np.cos(lidar.config.angles[ahead])
        np.testing.assert_allclose(ranges[ahead], expected, rtol=0, atol=1e-9)


def test_moving_obstacle_is_seen_where_it_was_at_each_beam() -> None:
    """A circle moving at 1.5 m/s past a standing sensor: beam i sees it where it was
    (n - 1 - i) dt before now, ``centre - velocity * tau``."""
    dt, n, radius = 5e-4, 360, 0.3
    mover = Obstacle(Circle(radius), (3.0, 1.0), motion=Bounce((0.0, 1.5), (2.5, 0.2, 3.5, 3.8)))
    world = world_with([mover], start=(1.0, 2.0, 0.0))
    lidar = Lidar(LidarConfig(num_beams=n, range_max=10.0, time_increment=dt), world)
    for _ in range(5):
        world.step(np.zeros(2))
        lidar.record_motion(np.zeros(2))
    ranges = lidar.scan().ranges
    taus = dt * np.arange(n - 1, -1, -1.0)
    centre = world.obstacle_positions[0] - np.outer(taus, (0.0, 1.5)) - (1.0, 2.0)
    d = np.column_stack((np.cos(lidar.config.angles), np.sin(lidar.config.angles)))
    along = np.einsum("ij,ij->i", d, centre)
    across = d[:, 1] * centre[:, 0] - d[:, 0] * centre[:, 1]
    hit = (np.abs(across) < radius - 1e-3) & (along > 0.0)
    assert hit.sum() > 5
    expected = along[hit] - np.sqrt(radius**2 - across[hit] ** 2)
    np.testing.assert_allclose(ranges[hit], expected, rtol=0, atol=1e-9)


def test_sweep_before_the_start_is_the_standing_robot() -> None:
    world = world_with([Obstacle(Box(0.5, 0.5), (3.0, 3.0))])
    skewed = Lidar(LidarConfig(time_increment=5e-4), world).scan().ranges
    assert_scans_agree(skewed, Lidar(LidarConfig(), world).scan().ranges)


@pytest.mark.parametrize("seed", [1, 2])
def test_skew_kernels_match_numpy_reference(seed: int) -> None:
    """Moving obstacles, a mount, the robot driving and turning: numba vs numpy."""
    world = World(grid_scenario(seed, moving=8), BURGER, np.random.default_rng(seed))
    cfg = LidarConfig(num_beams=540, range_max=6.0, time_increment=3e-4, mount=(0.1, 0.02, 0.3))
    lidars = [Lidar(cfg, world), Lidar(replace(cfg, backend="numpy"), world)]
    rng = np.random.default_rng(seed)
    for _ in range(4):
        u = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-2.5, 2.5)])
        world.step(u)
        for lidar in lidars:
            lidar.record_motion(u)
        ours, reference = (lidar.scan().ranges for lidar in lidars)
        assert np.isfinite(ours).sum() > 100
        assert_scans_agree(ours, reference)
    sweep = lidars[0]._sweep
    out = np.empty((cfg.num_beams, 5))
    sweep_poses(sweep.taus, sweep.history_pose, sweep.history_input, 0.1, *cfg.mount, out)
    reference = sweep_poses_numpy(
        sweep.taus, sweep.history_pose, sweep.history_input, 0.1, cfg.mount
    )
    np.testing.assert_allclose(out, reference, rtol=0, atol=1e-12)


def test_cast_from_one_origin_equals_the_culled_cast() -> None:
    """Every beam from the same pose at tau = 0: the brute-force kernel and its numpy
    reference give the angularly culled scan of :func:`cast_rays`."""
    world = World(grid_scenario(3, moving=4), BURGER, np.random.default_rng(3))
    cfg = LidarConfig(num_beams=720, range_max=8.0)
    culled = Lidar(cfg, world).scan().ranges
    t = world.shape_tables
    x, y, theta = world.robot_pose
    origins = np.tile((x, y, theta, math.cos(theta), math.sin(theta)), (cfg.num_beams, 1))
    taus = np.zeros(cfg.num_beams)
    angles = cfg.angles
    beams = (angles, np.cos(angles), np.sin(angles))
    args = (origins, *beams, taus, world.centre_table, world.velocity_table())
    tables = (t.seg_start, t.seg_end, t.seg_normal, t.seg_owner, t.circle_owner, t.circle_radius)
    ranges = np.empty(cfg.num_beams)
    cast_rays_from(*args, *tables, cfg.range_min, cfg.range_max, ranges)
    assert_scans_agree(ranges, culled)
    assert_scans_agree(cast_rays_from_numpy(*args, *tables, cfg.range_min, cfg.range_max), culled)


# ---------------------------------------------------------------- noise, mixed pixels
def test_range_noise_grows_with_range() -> None:
    world = world_with(arena=(0.0, 0.0, 20.0, 4.0), start=(1.0, 2.0, 0.0))
    cfg = LidarConfig(num_beams=2, fov=1e-6, range_max=30.0, noise_std=0.01, noise_per_metre=0.02)
    back = Lidar(replace(cfg, angle_min=math.pi), world)  # the wall 1 m behind
    ahead = Lidar(cfg, world)  # the wall 19 m ahead
    rng = np.random.default_rng(5)
    near = np.array([back.scan(rng).ranges for _ in range(2000)])
    far = np.array([ahead.scan(rng).ranges for _ in range(2000)])
    assert near.std() == pytest.approx(0.02, rel=0.1)  # max(0.01, 0.02 * 1 m)
    assert far.std() == pytest.approx(0.38, rel=0.1)  # 0.02 * 19 m
    assert near.mean() == pytest.approx(1.0, abs=0.003)


def test_mixed_pixels_appear_only_at_depth_edges() -> None:
    world = world_with([Obstacle(Box(0.4, 0.4), (3.0, 2.0))], start=(1.0, 2.0, 0.0))
    cfg = LidarConfig(num_beams=720, range_max=6.0)
    ideal = Lidar(cfg, world).scan().ranges
    noisy = Lidar(replace(cfg, mixed_pixel_prob=1.0, mixed_pixel_jump=0.3), world)
    ranges = noisy.scan(np.random.default_rng(0)).ranges
    changed = np.flatnonzero(ranges != ideal)
    jumps = np.maximum(np.abs(ideal - np.roll(ideal, 1)), np.abs(ideal - np.roll(ideal, -1)))
    assert 2 <= len(changed) <= 4  # the box's two silhouette edges, a beam on each side
    assert np.all(jumps[changed] > 0.3)
    low = np.minimum(np.roll(ideal, 1), np.roll(ideal, -1))[changed]
    high = np.maximum(np.roll(ideal, 1), np.roll(ideal, -1))[changed]
    assert np.all((ranges[changed] >= low) & (ranges[changed] <= high))


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_culled_skew_cast_matches_the_unculled_reference_under_fast_motion(seed: int) -> None:
    """Origins scattered along a fast sweep, obstacles at up to 5 m/s: the per-chunk cone
    culling of :func:`cast_rays_from` loses no hit of the dense numpy reference."""
    rng = np.random.default_rng(seed)
    world = World(grid_scenario(seed, moving=8), BURGER, np.random.default_rng(seed))
    n = 1081
    taus = np.linspace(0.025, 0.0, n)
    start = world.robot_pose
    heading = start[2] - 4.0 * taus
    origins = np.column_stack(
        (
            start[0] + 3.0 * taus + 0.002 * rng.standard_normal(n),
            start[1] - 2.0 * taus,
            heading,
            np.cos(heading),
            np.sin(heading),
        )
    )
    angles = np.linspace(-2.35, 2.35, n)
    velocities = np.zeros_like(world.centre_table)
    velocities[:-1] = rng.uniform(-3.5, 3.5, size=(len(velocities) - 1, 2))
    t = world.shape_tables
    tables = (t.seg_start, t.seg_end, t.seg_normal, t.seg_owner, t.circle_owner, t.circle_radius)
    args = (origins, angles, np.cos(angles), np.sin(angles), taus, world.centre_table, velocities)
    ranges = np.empty(n)
    cast_rays_from(*args, *tables, 0.05, 12.0, ranges)
    assert np.isfinite(ranges).sum() > 500
    assert_scans_agree(ranges, cast_rays_from_numpy(*args, *tables, 0.05, 12.0))


@pytest.mark.parametrize("preset", ["lds-01", "hokuyo-urg-04lx", "hokuyo-utm-30lx"])
def test_every_effect_on_numba_and_numpy_give_the_same_scans(preset: str) -> None:
    world = World(grid_scenario(5, moving=8), BURGER, np.random.default_rng(5))
    cfg = replace(LIDAR_PRESETS[preset], mount=(0.05, 0.01, 0.2))
    lidars = [Lidar(cfg, world), Lidar(replace(cfg, backend="numpy"), world)]
    rngs = [np.random.default_rng(9), np.random.default_rng(9)]
    for _ in range(3):
        u = np.array([0.2, 1.5])
        world.step(u)
        scans = []
        for lidar, rng in zip(lidars, rngs, strict=True):
            lidar.record_motion(u)
            scans.append(lidar.scan(rng).ranges)
        np.testing.assert_array_equal(np.isnan(scans[0]), np.isnan(scans[1]))
        assert_scans_agree(scans[0], scans[1])
