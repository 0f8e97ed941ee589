"""Random scenario generator: config checks, determinism, and solvability over many seeds."""

from __future__ import annotations

import itertools
import math
from collections import Counter

import numpy as np
import pymunk
import pytest

from zcbf_gym.envs.free_space import FreeSpaceGrid
from zcbf_gym.envs.generator import (
    GenerationError,
    GeneratorConfig,
    generate_scenario,
    resolve_scenario,
)
from zcbf_gym.envs.geometry import point_clearance, shapes_overlap, swept_shapes
from zcbf_gym.envs.layouts import LAYOUT_NAMES, get_layout
from zcbf_gym.envs.scenario import (
    Bounce,
    Box,
    Circle,
    Obstacle,
    Orbit,
    Polygon,
    RandomWalk,
    Scenario,
    Waypoints,
)
from zcbf_gym.envs.scenario_io import save_scenario

CROWDED = GeneratorConfig(n_static=20, n_dynamic=5, n_goals=3)


# ---------------------------------------------------------------- config
@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        (dict(arena_size=(0.0, 5.0)), "arena_size"),
        (dict(n_static=-1), "n_static"),
        (dict(n_goals=0), "n_goals"),
        (dict(shape_mix=(0, 0, 0)), "shape_mix"),
        (dict(shape_mix=(1, -1, 1)), "shape_mix"),
        (dict(shape_mix={"star": 1.0}), "shape_mix"),
        (dict(motion_mix=(1, 1)), "motion_mix"),
        (dict(size_range=(0.5, 0.2)), "size_range"),
        (dict(speed_range=(0.0, 0.1)), "speed_range"),
        (dict(motion_extent=(1.0, math.inf)), "motion_extent"),
        (dict(min_gap=-0.1), "min_gap"),
        (dict(robot_radius=0.0), "robot_radius"),
        (dict(grid_resolution=0.0), "grid_resolution"),
        (dict(max_attempts=0), "max_attempts"),
    ],
)
def test_bad_config_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=rf"GeneratorConfig.{field}"):
        GeneratorConfig(**kwargs)


def test_config_defaults_and_mapping_mixes():
    config = GeneratorConfig(shape_mix={"box": 2.0}, motion_mix={"orbit": 1.0}, arena_size=[8, 6])
    assert config.shape_mix == (0.0, 2.0, 0.0)
    assert config.motion_mix == (0.0, 0.0, 1.0, 0.0)
    assert config.arena_size == (8.0, 6.0)
    assert config.arena.bounds == (-4.0, -3.0, 4.0, 3.0)
    assert GeneratorConfig().speed_range[1] <= 0.5 * 0.22  # half the Burger's top speed
    hash(config)


# ---------------------------------------------------------------- determinism
def test_same_seed_same_scenario_different_seed_different():
    a = generate_scenario(CROWDED, np.random.default_rng(7))
    b = generate_scenario(CROWDED, np.random.default_rng(7))
    c = generate_scenario(CROWDED, np.random.default_rng(8))
    assert a == b and hash(a) == hash(b)
    assert a != c


def test_counts_kinds_and_ranges_follow_the_config():
    config = GeneratorConfig(
        n_static=7, n_dynamic=3, n_goals=2, size_range=(0.3, 0.5), speed_range=(0.05, 0.08)
    )
    for seed in range(20):
        s = generate_scenario(config, np.random.default_rng(seed))
        assert len(s.static_obstacles) == 7 and len(s.moving_obstacles) == 3
        assert len(s.goals) == 2 and s.name == "random"
        for obstacle in s.moving_obstacles:
            assert 0.05 - 1e-12 <= obstacle.speed <= 0.08 + 1e-12
        for obstacle in s.obstacles:
            shape = obstacle.shape
            if isinstance(shape, Circle):
                assert 0.3 <= 2 * shape.radius <= 0.5
            elif isinstance(shape, Box):
                assert 0.3 <= shape.width <= 0.5 and 0.3 <= shape.height <= 0.5
            else:
                radii = np.hypot(*np.array(shape.vertices).T)
                assert np.allclose(radii, radii[0]) and 0.3 <= 2 * radii[0] <= 0.5


@pytest.mark.parametrize(
    ("kind", "cls"),
    [("bounce", Bounce), ("waypoints", Waypoints), ("orbit", Orbit), ("random_walk", RandomWalk)],
)
def test_one_hot_motion_mix_gives_only_that_motion(kind, cls):
    config = GeneratorConfig(n_static=3, n_dynamic=3, motion_mix={kind: 1.0})
    s = generate_scenario(config, np.random.default_rng(0))
    assert all(isinstance(o.motion, cls) for o in s.moving_obstacles)


@pytest.mark.parametrize(("kind", "cls"), [("circle", Circle), ("box", Box), ("polygon", Polygon)])
def test_one_hot_shape_mix_gives_only_that_shape(kind, cls):
    s = generate_scenario(GeneratorConfig(shape_mix={kind: 1.0}), np.random.default_rng(0))
    assert all(isinstance(o.shape, cls) for o in s.obstacles)


# ---------------------------------------------------------------- solvability
def _check_generated(s: Scenario, config: GeneratorConfig) -> None:
    body = pymunk.Body(body_type=pymunk.Body.STATIC)
    footprints = [swept_shapes(o, body) for o in s.obstacles]
    # Gaps between obstacles (moving ones with their swept area) and to the walls.
    for a, b in itertools.combinations(footprints, 2):
        assert not shapes_overlap(a, b, max(config.min_gap - 1e-6, 0.0))
    arena = s.arena
    for shapes in footprints:
        for shape in shapes:
            bb = shape.bb
            assert bb.left >= arena.x_min + config.min_gap - 1e-9
            assert bb.top <= arena.y_max - config.min_gap + 1e-9
    # Start and goals clear (pymunk distances) and far enough apart.
    points = [s.start[:2], *s.goals]
    all_shapes = [shape for shapes in footprints for shape in shapes]
    for point in points:
        assert point_clearance(all_shapes, point) >= s.clearance
    for p, q in itertools.pairwise(points):
        assert math.dist(p, q) >= config.min_goal_distance - 0.5 * config.grid_resolution
    # Connected around static obstacles AND swept areas, on an independently built grid.
    assert FreeSpaceGrid.of_scenario(s, config.grid_resolution).connected(points)


def test_two_hundred_seeds_are_valid_clear_and_connected():
    config = GeneratorConfig(n_static=12, n_dynamic=3, n_goals=2)
    for seed in range(200):
        _check_generated(generate_scenario(config, np.random.default_rng(seed)), config)


def test_crowded_configs_stay_valid_and_connected():
    for seed in range(40):
        _check_generated(generate_scenario(CROWDED, np.random.default_rng(1000 + seed)), CROWDED)


def test_tight_gaps_still_connected():
    # With no gap rule obstacles may wall off pockets; starts and goals must avoid them.
    config = GeneratorConfig(
        n_static=40, n_dynamic=0, min_gap=0.0, size_range=(0.4, 1.2), n_goals=3
    )
    for seed in range(40):
        _check_generated(generate_scenario(config, np.random.default_rng(seed)), config)


def test_impossible_config_raises_a_clear_error():
    config = GeneratorConfig(
        arena_size=(3.0, 3.0), n_static=60, max_attempts=3, placement_attempts=20
    )
    with pytest.raises(GenerationError, match="no valid scenario in 3 attempts"):
        generate_scenario(config, np.random.default_rng(0))
    assert issubclass(GenerationError, ValueError)


def test_generator_arguments_are_type_checked():
    with pytest.raises(TypeError, match="rng"):
        generate_scenario(GeneratorConfig(), 3)
    with pytest.raises(TypeError, match="config"):
        generate_scenario({"n_static": 3}, np.random.default_rng(0))


def test_all_shape_and_motion_kinds_appear_with_the_default_mix():
    counts: Counter = Counter()
    for seed in range(30):
        s = generate_scenario(CROWDED, np.random.default_rng(seed))
        counts.update(type(o.shape).__name__ for o in s.obstacles)
        counts.update(type(o.motion).__name__ for o in s.moving_obstacles)
    assert {"Circle", "Box", "Polygon", "Bounce", "Waypoints", "Orbit", "RandomWalk"} <= set(counts)


# ---------------------------------------------------------------- resolve_scenario
def test_resolve_every_kind_of_spec(tmp_path):
    rng = np.random.default_rng(0)
    for name in LAYOUT_NAMES:
        assert resolve_scenario(name, rng) == get_layout(name)
    layout = get_layout("paper-static-5")
    assert resolve_scenario(layout) is layout
    path = save_scenario(layout, tmp_path / "course.yml")
    assert resolve_scenario(path) == layout
    assert resolve_scenario(str(path)) == layout
    drawn = resolve_scenario("random", np.random.default_rng(3), n_static=4, n_dynamic=1)
    assert drawn == generate_scenario(
        GeneratorConfig(n_static=4, n_dynamic=1), np.random.default_rng(3)
    )
    config = GeneratorConfig(n_static=2)
    assert resolve_scenario(config, np.random.default_rng(1)) == generate_scenario(
        config, np.random.default_rng(1)
    )


def test_resolve_errors_are_explicit():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=r"unknown generator settings \['n_obstacles'\]"):
        resolve_scenario("random", rng, n_obstacles=3)
    with pytest.raises(ValueError, match="only apply to spec 'random'"):
        resolve_scenario("paper-dynamic", rng, n_static=3)
    with pytest.raises(ValueError, match="paper-static-1, paper-static-5"):
        resolve_scenario("paper-static-3", rng)
    with pytest.raises(ValueError, match="needs rng"):
        resolve_scenario("random")
    with pytest.raises(ValueError, match=r"GeneratorConfig.n_goals"):
        resolve_scenario("random", rng, n_goals=0)


@pytest.mark.parametrize("seed", range(10))
def test_gap_field_shortcuts_agree_with_pymunk(seed):
    """Certain accepts never overlap; cells the sampler skips always would."""
    from zcbf_gym.envs.geometry import bounding_radius
    from zcbf_gym.envs.obstacle_draws import GapField, _inscribed_radius

    rng = np.random.default_rng(seed)
    placed = generate_scenario(GeneratorConfig(n_static=8, n_dynamic=3), rng)
    gap = 0.6
    field = GapField((-5.0, -5.0, 5.0, 5.0), gap + 0.5)
    for obstacle in placed.obstacles:
        field.add(obstacle)
    body = pymunk.Body(body_type=pymunk.Body.STATIC)
    placed_shapes = [s for o in placed.obstacles for s in swept_shapes(o, body)]
    shape = Box(0.4, 0.25)
    accepted = rejected = 0
    for _ in range(300):
        x, y = rng.uniform(-5.0, 5.0, 2)
        col = min(int((x + 5.0) / field.dx), field.xs.size - 1)
        row = min(int((y + 5.0) / field.dy), field.ys.size - 1)
        cell = row * field.xs.size + col
        candidate = swept_shapes(Obstacle(shape, (x, y), float(rng.uniform(-3, 3))), body)
        overlap = shapes_overlap(candidate, placed_shapes, gap)
        if field.certainly_clear(cell, gap + bounding_radius(shape)):
            assert not overlap
            accepted += 1
        if field.upper.flat[cell] < gap + _inscribed_radius(shape) - field.half_diagonal:
            assert overlap
            rejected += 1
    assert accepted > 20 and rejected > 20


# ---------------------------------------------------------------- input hardening
@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        (dict(arena_size=(10,)), ValueError, r"arena_size must hold 2 real numbers, got \(10,\)"),
        (dict(arena_size=10.0), TypeError, r"arena_size must be a sequence of 2 real numbers"),
        (dict(arena_size=("10", 10)), TypeError, r"arena_size\[0\] must be a real number"),
        (dict(arena_size=(0.3, 0.3)), ValueError, r"arena_size \(0.3, 0.3\) m must exceed 2 \("),
        (dict(arena_size=(1.0, 1.0)), ValueError, r"arena_size .* must exceed 2 min_gap"),
        (
            dict(arena_size=(1000, 1000)),
            ValueError,
            r"arena_size\[0\] must be .* in \(0.0, 100.0\]",
        ),
        (dict(grid_resolution=1e-4), ValueError, r"grid_resolution 0.0001 m .* at most 4000000"),
        (dict(n_dynamic=1.5), TypeError, r"n_dynamic must be an int in \[0, 1000\]"),
        (dict(n_goals=True), TypeError, r"n_goals must be an int"),
        (dict(n_static=10**12), ValueError, r"n_static must be an int in \[0, 1000\]"),
        (dict(n_static=900, n_dynamic=900), ValueError, r"n_static \+ n_dynamic must be <= 1000"),
        (dict(n_goals=10**6), ValueError, r"n_goals must be an int in \[1, 100\]"),
        (dict(max_attempts=10**9), ValueError, r"max_attempts must be an int in \[1, 10000\]"),
        (dict(speed_range=(100, 200)), ValueError, r"speed_range must satisfy .* <= 5.0"),
        (dict(size_range=(0.2,)), ValueError, r"size_range must hold 2 real numbers"),
        (dict(min_goal_distance=50.0), ValueError, r"min_goal_distance must be < 13.7"),
        (dict(min_gap="0.6"), TypeError, r"min_gap must be a real number >= 0"),
    ],
)
def test_garbage_configs_are_refused_up_front(kwargs, error, message):
    with pytest.raises(error, match=f"GeneratorConfig.{message}"):
        GeneratorConfig(**kwargs)


def test_small_arenas_without_obstacles_and_the_cell_cap_itself_are_fine():
    config = GeneratorConfig(arena_size=(1.0, 1.0), n_static=0, n_dynamic=0, min_goal_distance=0.2)
    scenario = generate_scenario(config, np.random.default_rng(0))
    assert scenario.obstacles == ()
    GeneratorConfig(arena_size=(100.0, 100.0), grid_resolution=0.05)  # exactly 4e6 cells


def test_the_env_refuses_the_same_before_any_reset():
    from zcbf_gym.envs.navigation import NavigationEnv

    with pytest.raises(ValueError, match=r"GeneratorConfig\.arena_size"):
        NavigationEnv(arena_size=(0.3, 0.3))
    with pytest.raises(ValueError, match=r"GeneratorConfig\.speed_range"):
        NavigationEnv(speed_range=(100, 200))


@pytest.mark.parametrize(("value", "error"), [(("a", 1, 1), TypeError), ("abc", TypeError)])
def test_non_numeric_weights_are_named(value, error):
    with pytest.raises(error, match=r"GeneratorConfig\.shape_mix"):
        GeneratorConfig(shape_mix=value)
