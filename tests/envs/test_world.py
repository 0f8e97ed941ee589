"""Tests for zcbf_gym.envs.world: exact kinematics, collisions, clearance, ground truth."""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pytest

from zcbf_gym.common import ROBOT_PRESETS, RobotSpec, unicycle_step
from zcbf_gym.envs.geometry import bounding_radius, point_clearance, swept_shapes
from zcbf_gym.envs.layouts import get_layout
from zcbf_gym.envs.scenario import (
    Arena,
    Bounce,
    Box,
    Circle,
    Obstacle,
    Polygon,
    Scenario,
)
from zcbf_gym.envs.world import OBSTACLE_FILTER, World

BURGER = ROBOT_PRESETS["turtlebot3_burger"]


from support.world_cases import grid_scenario  # noqa: E402


def corridor(obstacles=(), start=(1.0, 1.0, 0.0)) -> Scenario:
    return Scenario(Arena(0.0, 0.0, 6.0, 2.0), tuple(obstacles), start, ((5.0, 1.0),))


# ---------------------------------------------------------------- robot kinematics
def test_robot_matches_analytic_unicycle() -> None:
    world = World(corridor(start=(1.0, 1.0, 0.3)), BURGER, np.random.default_rng(0))
    rng = np.random.default_rng(1)
    pose = np.array([1.0, 1.0, 0.3])
    for _ in range(40):
        u = rng.uniform([-0.05, -1.0], [0.05, 1.0])
        assert not world.step(u)
        for _ in range(world.substeps):
            pose = unicycle_step(pose, u[0], u[1], world.dt)
        np.testing.assert_allclose(world.robot_pose[:2], pose[:2], atol=1e-15)
        assert world.robot_heading_unwrapped == pytest.approx(pose[2], abs=1e-15)
        body = world.robot_body
        np.testing.assert_allclose(tuple(body.position), pose[:2], atol=1e-12)
        assert body.angle == pytest.approx(pose[2], abs=1e-12)
    assert world.time == pytest.approx(4.0, abs=1e-12)


def test_full_turn_in_place_returns_to_start_and_wraps_heading() -> None:
    world = World(corridor(), BURGER, np.random.default_rng(0), control_period=0.25)
    for _ in range(8):
        world.step(np.array([0.0, math.pi]))  # 2 pi over 2 s
    np.testing.assert_allclose(world.robot_pose, [1.0, 1.0, 0.0], atol=1e-12)
    assert world.robot_heading_unwrapped == pytest.approx(2 * math.pi)


# ---------------------------------------------------------------- collisions
def test_collision_stops_at_first_touching_substep() -> None:
    # Box face at x = 2.0; robot front reaches it after (2.0 - 1.105) / 0.5 = 1.79 s.
    wall = Obstacle(Box(0.4, 1.0), (2.2, 1.0))
    world = World(corridor([wall]), BURGER, np.random.default_rng(0), substeps=4)
    steps = 0
    while not world.step(np.array([0.5, 0.0])):
        steps += 1
        assert steps < 100
    # First substep end with x >= 1.895: t = 1.8 s (substeps of 0.025 s).
    assert world.time == pytest.approx(1.8, abs=1e-12)
    assert world.robot_pose[0] == pytest.approx(1.0 + 0.5 * 1.8, abs=1e-12)
    assert world.in_collision()
    assert world.min_clearance() == pytest.approx(2.0 - (1.9 + 0.105), abs=1e-12)


@pytest.mark.parametrize("offset", [1e-9, -1e-9])
def test_collision_is_exact_at_contact(offset: float) -> None:
    robot = RobotSpec("disc", radius=0.5, v_max=1.0, w_max=1.0)
    for obstacle, contact_x in [
        (Obstacle(Circle(0.3), (3.0, 1.0)), 2.7),
        (Obstacle(Box(0.6, 0.6), (3.0, 1.0), angle=0.0), 2.7),
        (Obstacle(Polygon(((0.0, -0.3), (0.3, 0.0), (0.0, 0.3), (-0.3, 0.0))), (3.0, 1.0)), 2.7),
    ]:
        x = contact_x - 0.5 - offset  # gap = offset
        scenario = Scenario(
            Arena(0, 0, 6, 2.2), (obstacle,), (1.0, 1.0, 0.0), ((5.4, 1.0),), robot_radius=0.5
        )
        world = World(scenario, robot, np.random.default_rng(0), control_period=0.1, substeps=1)
        world.step(np.array([(x - 1.0) / 0.1, 0.0]))
        assert world.robot_pose[0] == pytest.approx(x, abs=1e-13)
        assert world.in_collision() == (offset < 0)
        assert world.min_clearance() == pytest.approx(offset, abs=1e-12)


def test_walls_collide() -> None:
    world = World(corridor(start=(1.0, 1.0, math.pi / 2)), BURGER, np.random.default_rng(0))
    assert world.min_clearance() == pytest.approx(1.0 - 0.105, abs=1e-12)
    steps = 0
    while not world.step(np.array([0.22, 0.0])):
        steps += 1
        assert steps < 60
    assert world.robot_pose[1] + 0.105 >= 2.0
    assert world.robot_pose[1] + 0.105 < 2.0 + 0.22 * world.dt + 1e-12


# ---------------------------------------------------------------- clearance
def independent_clearance(world: World) -> float:
    """Nearest distance from the robot disc to every shape, by per-shape pymunk point queries
    plus the walls by hand (no spatial index involved)."""
    x, y, _ = world.robot_pose
    a = world.scenario.arena
    best = min(x - a.x_min, a.x_max - x, y - a.y_min, a.y_max - y)
    shapes = [s for group in world.obstacle_shapes for s in group]
    return min(best, point_clearance(shapes, (x, y))) - world.robot.radius


def test_min_clearance_matches_independent_computation_over_rollouts() -> None:
    for seed in range(6):
        scenario = grid_scenario(seed)
        world = World(scenario, BURGER, np.random.default_rng(seed))
        rng = np.random.default_rng(100 + seed)
        for _ in range(60):
            world.step(rng.uniform([-0.1, -2.0], [0.22, 2.0]))
            if world.collided:
                break
            assert world.min_clearance() == pytest.approx(independent_clearance(world), abs=1e-12)
            assert world.in_collision() == (world.min_clearance() <= 0.0)


# ---------------------------------------------------------------- obstacles
def test_obstacle_bodies_follow_motions_and_stay_in_swept_area() -> None:
    scenario = grid_scenario(3, moving=12)
    world = World(scenario, BURGER, np.random.default_rng(3))
    body = pymunk.Body(body_type=pymunk.Body.STATIC)
    swept = [swept_shapes(o, body) for o in world.obstacles]
    moving = [i for i, o in enumerate(world.obstacles) if o.is_moving]
    assert len(moving) == 12
    for _ in range(300):
        world.step(np.zeros(2))
        states = world.obstacle_states()
        for i in moving:
            assert tuple(world.obstacle_bodies[i].position) == pytest.approx(
                tuple(states["positions"][i]), abs=1e-12
            )
            # The obstacle's actual shape lies inside its own swept area...
            for vertex in _shape_probe_points(world, i):
                assert point_clearance(swept[i], vertex) <= 1e-9
            # ...and touches no other obstacle.
            for hit in world.space.shape_query(world.obstacle_shapes[i][0]):
                assert hit.shape is world.robot_shape, (i, hit.shape)


def _shape_probe_points(world: World, index: int) -> np.ndarray:
    outline = world.obstacle_outlines()[index]
    if outline.shape == (3,):
        cx, cy, r = outline
        phi = np.linspace(0, 2 * math.pi, 16, endpoint=False)
        return np.column_stack((cx + r * np.cos(phi), cy + r * np.sin(phi)))
    return outline


def test_obstacle_states_ground_truth() -> None:
    world = World(grid_scenario(5), BURGER, np.random.default_rng(5))
    n = len(world.obstacles)
    states = world.obstacle_states()
    assert states["positions"].shape == (n, 2)
    assert states["velocities"].shape == (n, 2)
    np.testing.assert_array_equal(states["is_moving"], [o.is_moving for o in world.obstacles])
    np.testing.assert_array_equal(states["angles"], [o.angle for o in world.obstacles])
    np.testing.assert_allclose(
        states["bounding_radii"], [bounding_radius(o.shape) for o in world.obstacles]
    )
    assert np.all(states["velocities"][~states["is_moving"]] == 0.0)
    states["positions"][:] = 0.0  # fresh arrays: the world is unaffected
    assert not np.all(world.obstacle_states()["positions"] == 0.0)
    before = world.obstacle_states()
    world.step(np.zeros(2))
    after = world.obstacle_states()
    moved = (after["positions"] - before["positions"]) / world.control_period
    mean_velocity = 0.5 * (before["velocities"] + after["velocities"])
    # Over 0.1 s the finite difference matches the instantaneous velocities closely.
    np.testing.assert_allclose(moved, mean_velocity, atol=0.05)


def test_outlines_match_pymunk_shapes() -> None:
    world = World(grid_scenario(7), BURGER, np.random.default_rng(7))
    for _ in range(5):
        world.step(np.array([0.1, 0.5]))
    for outline, shapes in zip(world.obstacle_outlines(), world.obstacle_shapes, strict=True):
        shape = shapes[0]
        if isinstance(shape, pymunk.Circle):
            centre = shape.body.local_to_world(shape.offset)
            np.testing.assert_allclose(outline, [centre.x, centre.y, shape.radius], atol=1e-12)
        else:
            world_pts = [shape.body.local_to_world(v) for v in shape.get_vertices()]
            theirs = sorted((round(p.x, 9), round(p.y, 9)) for p in world_pts)
            ours = sorted((round(x, 9), round(y, 9)) for x, y in outline)
            assert theirs == ours


def test_same_seed_same_trajectory_bit_for_bit() -> None:
    def rollout(seed: int) -> np.ndarray:
        world = World(grid_scenario(11, moving=10), BURGER, np.random.default_rng(seed))
        trace = []
        for k in range(50):
            world.step(np.array([0.1, math.sin(k)]))
            trace.append(np.concatenate((world.robot_pose, world.obstacle_positions.ravel())))
        return np.array(trace)

    np.testing.assert_array_equal(rollout(1), rollout(1))
    assert not np.array_equal(rollout(1), rollout(2))  # the random walks differ


def test_no_space_overlap_query_filter_sees_robot() -> None:
    world = World(corridor(), BURGER, np.random.default_rng(0))
    hit = world.space.point_query_nearest((1.0, 1.0), 0.01, OBSTACLE_FILTER)
    assert hit is None  # the robot's own disc is filtered out


def test_teleport_updates_queries() -> None:
    world = World(corridor([Obstacle(Circle(0.3), (3.0, 1.0))]), BURGER, np.random.default_rng(0))
    world.teleport_robot((3.2, 1.0, 0.5))
    assert world.in_collision()
    world.teleport_robot((4.0, 1.0, 0.5))
    assert not world.in_collision()
    assert world.min_clearance() == pytest.approx(1.0 - 0.3 - 0.105, abs=1e-12)
    np.testing.assert_array_equal(world.robot_pose, [4.0, 1.0, 0.5])
    with pytest.raises(ValueError, match="finite"):
        world.teleport_robot((np.inf, 0.0, 0.0))


# ---------------------------------------------------------------- validation
def test_bad_arguments_are_rejected() -> None:
    scenario, rng = corridor(), np.random.default_rng(0)
    with pytest.raises(ValueError, match="control_period"):
        World(scenario, BURGER, rng, control_period=0.0)
    with pytest.raises(ValueError, match="substeps"):
        World(scenario, BURGER, rng, substeps=0)
    with pytest.raises(TypeError, match="substeps"):
        World(scenario, BURGER, rng, substeps=2.5)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="rng"):
        World(scenario, BURGER, 0)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="robot"):
        World(scenario, "burger", rng)  # type: ignore[arg-type]
    world = World(scenario, BURGER, rng)
    with pytest.raises(ValueError, match="finite"):
        world.step(np.array([np.nan, 0.0]))


# ---------------------------------------------------------------- continuous contact
# The fastest robot RobotSpec accepts (v_max <= 10 m/s); World.step itself does not clip.
FAST = RobotSpec("fast", radius=0.1, v_max=10.0, w_max=1.0)


def empty_arena(start, robot=BURGER) -> Scenario:
    return Scenario(
        Arena(-2.0, -3.0, 8.0, 3.0), (), start, ((7.0, 0.0),), robot_radius=robot.radius
    )


def test_long_substep_does_not_tunnel_through_the_wall() -> None:
    # The issue case: 1 s substeps carry the burger 0.22 m, more than its diameter.
    world = World(
        empty_arena((-1.23, 0.0, math.pi)),
        BURGER,
        np.random.default_rng(0),
        control_period=1.0,
        substeps=1,
    )
    xs = []
    while not world.step(np.array([BURGER.v_max, 0.0])):
        xs.append(world.robot_pose[0])
        assert len(xs) < 10
    x = world.robot_pose[0]
    assert xs == pytest.approx([-1.45, -1.67, -1.89], abs=1e-12)
    # Stopped at the first sample in contact: it overlaps by at most a quarter radius.
    assert -2.0 + BURGER.radius - 0.25 * BURGER.radius - 1e-12 <= x <= -2.0 + BURGER.radius
    assert world.in_collision()
    assert -0.25 * BURGER.radius - 1e-12 <= world.min_clearance() <= 0.0


@pytest.mark.parametrize("speed", [1.0, 30.0, 1e3])
@pytest.mark.parametrize("heading", [0.0, 0.7, math.pi, -2.0])
def test_fast_robot_stops_at_the_wall_it_drives_into(speed: float, heading: float) -> None:
    world = World(
        empty_arena((3.0, 0.0, heading), FAST),
        FAST,
        np.random.default_rng(0),
        control_period=1.0,
        substeps=1,
    )
    for _ in range(20):
        if world.step(np.array([speed, 0.3])):
            break
    assert world.collided
    x, y, _ = world.robot_pose
    assert -2.0 < x < 8.0 and -3.0 < y < 3.0  # the centre never leaves the arena
    assert -0.25 * FAST.radius - 1e-9 <= world.min_clearance() <= 0.0
    assert world.in_collision()


def test_very_fast_robot_in_paper_layout_collides_at_the_first_obstacle() -> None:
    scenario = get_layout("paper-static-1")
    world = World(scenario, FAST, np.random.default_rng(0))
    # The 1e3 m/s (World.step takes any input; the env clips it to U).
    assert world.step(np.array([1e3, 0.0]))
    arena = scenario.arena
    x, y, _ = world.robot_pose
    assert arena.x_min < x < arena.x_max and arena.y_min < y < arena.y_max
    assert math.isfinite(world.min_clearance()) and world.min_clearance() <= 0.0
    assert world.time <= world.control_period


@pytest.mark.parametrize(
    "sliver",
    [Box(0.002, 1.5), Polygon(((0.0, -0.75), (0.001, 0.0), (0.0, 0.75)))],
    ids=["thin-box", "needle-polygon"],
)
def test_thin_obstacle_is_not_jumped_over(sliver) -> None:
    # 0.5 m per substep against a 2 mm wall: the robot is caught on its near side.
    world = World(
        corridor([Obstacle(sliver, (3.0, 1.0))]),
        BURGER,
        np.random.default_rng(0),
        control_period=0.1,
        substeps=1,
    )
    for _ in range(10):
        if world.step(np.array([5.0, 0.0])):
            break
    assert world.collided
    assert world.robot_pose[0] < 3.0
    assert world.min_clearance() <= 0.0 and world.in_collision()


def test_fast_obstacle_does_not_jump_over_the_robot() -> None:
    # A 5 cm disc at 5 m/s (the fastest obstacle a scenario accepts) in one 1 s substep
    # moves 5 m, over twenty robot diameters: checked only at the substep's end it would
    # pass the robot unseen.
    region = (0.2, 1.6, 5.8, 2.0)
    dart = Obstacle(Circle(0.05), (0.5, 1.8), motion=Bounce((5.0, 0.0), region))
    scenario = Scenario(Arena(0.0, 0.0, 6.0, 4.0), (dart,), (3.0, 0.5, 0.0), ((5.0, 3.5),))
    world = World(scenario, BURGER, np.random.default_rng(0), control_period=1.0, substeps=1)
    world.teleport_robot((3.3, 1.8, 0.0))
    # The contact is caught inside the substep (the dart then finishes it, so it may have
    # moved off the robot by the step's end).
    assert world.step(np.zeros(2))
    assert world.collided
    assert world.robot_pose[0] == pytest.approx(3.3, abs=1e-12)


def test_contact_samples_fall_on_substep_ends_at_normal_speeds() -> None:
    # The burger and the generator's obstacles move far less than r / 4 per substep, so
    # each contact sample is a substep end and every pose is the exact unicycle arc.
    world = World(grid_scenario(2, moving=12), BURGER, np.random.default_rng(2))
    rng = np.random.default_rng(7)
    for _ in range(100):
        start = world.robot_pose
        u = rng.uniform([0.0, -2.84], [0.22, 2.84])
        collided = world.step(u)
        if collided:
            world.teleport_robot(world.scenario.start)
            continue
        expected = start
        for _ in range(world.substeps):
            expected = unicycle_step(expected, u[0], u[1], world.dt)
        expected[2] = math.remainder(expected[2], 2 * math.pi)
        np.testing.assert_allclose(world.robot_pose, expected, atol=1e-12)
        assert world.min_clearance() > 0.0 and not world.in_collision()


def test_pymunk_bodies_follow_the_world_lazily() -> None:
    world = World(grid_scenario(3, moving=6), BURGER, np.random.default_rng(3))
    for _ in range(5):
        world.step(np.array([0.1, 0.5]))
    x, y, theta = world.robot_pose
    assert tuple(world.robot_body.position) == pytest.approx((x, y), abs=0.0)
    assert math.remainder(world.robot_body.angle - theta, 2 * math.pi) == pytest.approx(0.0)
    hit = world.space.point_query_nearest((x, y), 100.0, OBSTACLE_FILTER)
    assert hit.distance - BURGER.radius == pytest.approx(world.min_clearance(), abs=1e-12)
