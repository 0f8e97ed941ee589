"""Seeded random scenarios that are always solvable.

:func:`generate_scenario` places moving obstacles first (their swept areas are the large
items), then static ones, each at least ``min_gap`` from every other obstacle and from
the walls (pymunk overlap tests from :mod:`zcbf_gym.envs.geometry`). It then rasterizes
the static obstacles AND the swept areas of the moving ones into a conservative
occupancy grid (:class:`FreeSpaceGrid`) and draws the start and every goal from ONE
connected component of the cells where the robot disc (``robot_radius +
clearance_margin``) fits. So the robot can always reach every goal without ever entering
an area a moving obstacle can sweep: no episode is unsolvable, whatever the obstacles
do. A layout without a suitable component is redrawn (at most ``max_attempts`` times,
then :class:`GenerationError`).

The same ``numpy.random.Generator`` state gives the same :class:`Scenario` (``==``).
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import pymunk

from zcbf_gym.envs.free_space import MAX_GRID_CELLS, FreeSpaceGrid, grid_cells, swept_bounds
from zcbf_gym.envs.geometry import shapes_overlap, swept_shapes, union_bounding_box
from zcbf_gym.envs.obstacle_draws import (
    MOTION_KINDS,
    SHAPE_KINDS,
    GapField,
    draw_moving,
    draw_static,
)
from zcbf_gym.envs.scenario import MAX_OBSTACLE_SPEED, Arena, Obstacle, Scenario


class GenerationError(ValueError):
    """The generator found no valid scenario within its retry budget (config too crowded)."""


def _weights(name: str, value: Any, kinds: tuple[str, ...]) -> tuple[float, ...]:
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - set(kinds))
        if unknown:
            raise ValueError(f"GeneratorConfig.{name}: unknown keys {unknown} (allowed: {kinds})")
        value = [value.get(kind, 0.0) for kind in kinds]
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise TypeError(
            f"GeneratorConfig.{name} must be {len(kinds)} weights {kinds}, got {value!r}"
        )
    if any(isinstance(w, (bool, np.bool_)) or not isinstance(w, numbers.Real) for w in value):
        raise TypeError(f"GeneratorConfig.{name} weights must be numbers, got {value!r}")
    weights = tuple(float(w) for w in value)
    if len(weights) != len(kinds):
        raise ValueError(f"GeneratorConfig.{name} needs {len(kinds)} weights {kinds}")
    if any(not math.isfinite(w) or w < 0.0 for w in weights) or sum(weights) <= 0.0:
        raise ValueError(
            f"GeneratorConfig.{name} weights must be finite, >= 0, with a positive sum; "
            f"got {weights}"
        )
    return weights


MAX_ARENA_SIDE = 100.0
"""Largest arena width or height [m] of a random scenario (its grids grow with the area)."""
MAX_OBSTACLES = 1000
"""Most obstacles (static + moving) per random scenario: placement is quadratic in them."""
MAX_GOALS = 100
MAX_ATTEMPTS = 10_000
"""Most ``max_attempts`` / ``placement_attempts``: beyond this a config is too crowded."""


def _pair(name: str, value: Any) -> tuple[float, float]:
    """``value`` as two finite floats, or a TypeError/ValueError naming the field."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise TypeError(f"GeneratorConfig.{name} must be a pair of numbers, got {value!r}")
    if len(value) != 2:
        raise ValueError(f"GeneratorConfig.{name} must have 2 entries, got {len(value)}: {value!r}")
    for entry in value:
        if isinstance(entry, (bool, np.bool_)) or not isinstance(entry, numbers.Real):
            raise TypeError(f"GeneratorConfig.{name} entries must be numbers, got {value!r}")
    low, high = (float(v) for v in value)
    if not (math.isfinite(low) and math.isfinite(high)):
        raise ValueError(f"GeneratorConfig.{name} entries must be finite, got {value!r}")
    return (low, high)


def _range(name: str, value: Any, upper: float = math.inf) -> tuple[float, float]:
    low, high = _pair(name, value)
    if not 0.0 < low <= high <= upper:
        raise ValueError(
            f"GeneratorConfig.{name} must satisfy 0 < low <= high <= {upper}, got {value}"
        )
    return (low, high)


@dataclass(frozen=True)
class GeneratorConfig:
    """What :func:`generate_scenario` draws.

    Args:
        arena_size: ``(width, height)`` [m] of the arena, centred on the origin; each in
            ``(0, 100]`` and more than twice the clearance (and twice ``min_gap`` when
            there are obstacles).
        n_static: number of static obstacles, in ``[0, 1000]`` (with ``n_dynamic``: at
            most 1000 together, :data:`MAX_OBSTACLES`).
        n_dynamic: number of moving obstacles, in ``[0, 1000]``.
        shape_mix: relative weights of ``(circle, box, polygon)``; a mapping
            ``{"circle": w, ...}`` is accepted too.
        size_range: ``(low, high)`` [m] of an obstacle's size: a circle's diameter, each
            side of a box, a polygon's circumscribed diameter.
        min_gap: free space [m] kept between any two obstacles (moving ones with their
            swept area) and between an obstacle and the walls; >= 0. The default 0.6 m
            lets the robot (0.21 m wide) pass between any two of them with its buffers.
        speed_range: ``(low, high)`` [m/s] of the moving obstacles' speed, high <= 5
            (:data:`~zcbf_gym.envs.scenario.MAX_OBSTACLE_SPEED`); by default at most half
            the TurtleBot3 Burger's 0.22 m/s.
        motion_mix: relative weights of ``(bounce, waypoints, orbit, random_walk)``; a
            mapping is accepted too.
        motion_extent: ``(low, high)`` [m] of how far a moving obstacle travels: the
            length of a bounce region or a waypoint path, an orbit's diameter.
        n_goals: number of goals, in ``[1, 100]``, visited in order.
        min_goal_distance: smallest distance [m] from the start to the first goal and
            between consecutive goals; >= 0 and shorter than the arena's free diagonal.
        robot_radius: robot footprint radius [m] for the clearance and path checks.
        clearance_margin: extra free space [m] around the start and goals (>= 0).
        grid_resolution: cell size [m] of the connectivity grid (> 0; finer is slower
            and admits narrower passages); the grid may have at most
            :data:`MAX_GRID_CELLS` cells.
        max_attempts: whole-scenario redraws before :class:`GenerationError`, in
            ``[1, 10000]``.
        placement_attempts: tries per obstacle before the scenario is redrawn, in
            ``[1, 10000]``.
    """

    arena_size: tuple[float, float] = (10.0, 10.0)
    n_static: int = 10
    n_dynamic: int = 2
    shape_mix: tuple[float, float, float] = (0.4, 0.4, 0.2)
    size_range: tuple[float, float] = (0.2, 0.6)
    min_gap: float = 0.6
    speed_range: tuple[float, float] = (0.05, 0.11)
    motion_mix: tuple[float, float, float, float] = (0.3, 0.3, 0.2, 0.2)
    motion_extent: tuple[float, float] = (1.0, 2.5)
    n_goals: int = 1
    min_goal_distance: float = 3.0
    robot_radius: float = 0.105
    clearance_margin: float = 0.05
    grid_resolution: float = 0.05
    max_attempts: int = 50
    placement_attempts: int = 100

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        width, height = _pair("arena_size", self.arena_size)
        if not (0.0 < width <= MAX_ARENA_SIDE and 0.0 < height <= MAX_ARENA_SIDE):
            raise ValueError(
                f"GeneratorConfig.arena_size must be (width, height) in (0, {MAX_ARENA_SIDE}] "
                f"[m], got {self.arena_size}"
            )
        set_(self, "arena_size", (width, height))
        set_(self, "shape_mix", _weights("shape_mix", self.shape_mix, SHAPE_KINDS))
        set_(self, "motion_mix", _weights("motion_mix", self.motion_mix, MOTION_KINDS))
        set_(self, "size_range", _range("size_range", self.size_range))
        set_(self, "speed_range", _range("speed_range", self.speed_range, MAX_OBSTACLE_SPEED))
        set_(self, "motion_extent", _range("motion_extent", self.motion_extent))
        for name, low, high in (
            ("n_static", 0, MAX_OBSTACLES),
            ("n_dynamic", 0, MAX_OBSTACLES),
            ("n_goals", 1, MAX_GOALS),
            ("max_attempts", 1, MAX_ATTEMPTS),
            ("placement_attempts", 1, MAX_ATTEMPTS),
        ):
            value = getattr(self, name)
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, np.integer))
                or not low <= value <= high
            ):
                raise ValueError(
                    f"GeneratorConfig.{name} must be an int in [{low}, {high}], got {value!r}"
                )
            set_(self, name, int(value))
        if self.n_static + self.n_dynamic > MAX_OBSTACLES:
            raise ValueError(
                f"GeneratorConfig.n_static + n_dynamic must be <= {MAX_OBSTACLES}, got "
                f"{self.n_static} + {self.n_dynamic}"
            )
        for name, strict in (
            ("min_gap", False),
            ("min_goal_distance", False),
            ("robot_radius", True),
            ("clearance_margin", False),
            ("grid_resolution", True),
        ):
            value = getattr(self, name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
                raise TypeError(f"GeneratorConfig.{name} must be a number, got {value!r}")
            value = float(value)
            if not math.isfinite(value) or value < 0.0 or (strict and value == 0.0):
                bound = "> 0" if strict else ">= 0"
                raise ValueError(f"GeneratorConfig.{name} must be finite and {bound}, got {value}")
            set_(self, name, value)
        self._check_sizes()

    def _check_sizes(self) -> None:
        """Refuse up front what would exhaust memory or can never fit, naming the fields."""
        width, height = self.arena_size
        cells = grid_cells(self.arena, self.grid_resolution)
        if cells > MAX_GRID_CELLS:
            raise ValueError(
                f"GeneratorConfig.grid_resolution {self.grid_resolution} m on a {width} m x "
                f"{height} m arena gives {cells:.3g} grid cells; at most {MAX_GRID_CELLS} "
                f"are allowed (grid_resolution >= "
                f"{math.sqrt(width * height / MAX_GRID_CELLS):.3g} m)"
            )
        clearance = self.robot_radius + self.clearance_margin
        if min(width, height) <= 2.0 * clearance:
            raise ValueError(
                f"GeneratorConfig.arena_size {self.arena_size} m must exceed 2 (robot_radius + "
                f"clearance_margin) = {2.0 * clearance:.3g} m on both sides (the robot must fit)"
            )
        if self.n_static + self.n_dynamic and min(width, height) <= 2.0 * self.min_gap:
            raise ValueError(
                f"GeneratorConfig.arena_size {self.arena_size} m must exceed 2 min_gap = "
                f"{2.0 * self.min_gap:.3g} m on both sides to hold obstacles (or set "
                "n_static = n_dynamic = 0)"
            )
        reach = math.hypot(width - 2.0 * clearance, height - 2.0 * clearance)
        if self.min_goal_distance >= reach:
            raise ValueError(
                f"GeneratorConfig.min_goal_distance must be < {reach:.3g} m (the free diagonal "
                f"of a {width} m x {height} m arena), got {self.min_goal_distance}"
            )

    @property
    def arena(self) -> Arena:
        width, height = self.arena_size
        return Arena(-0.5 * width, -0.5 * height, 0.5 * width, 0.5 * height)


# ---------------------------------------------------------------- sampling
def generate_scenario(config: GeneratorConfig, rng: np.random.Generator) -> Scenario:
    """Draw a valid, solvable scenario (see the module docstring).

    Args:
        config: what to draw.
        rng: the only source of randomness; the same state gives the same scenario.

    Raises:
        GenerationError: no valid scenario in ``config.max_attempts`` draws.
    """
    if not isinstance(config, GeneratorConfig):
        raise TypeError(f"config must be a GeneratorConfig, got {type(config).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    for _ in range(config.max_attempts):
        scenario = _try_generate(config, rng)
        if scenario is not None:
            return scenario
    raise GenerationError(
        f"no valid scenario in {config.max_attempts} attempts: {config.n_static} static + "
        f"{config.n_dynamic} moving obstacles with min_gap {config.min_gap} m and "
        f"{config.n_goals} goals >= {config.min_goal_distance} m apart do not fit a "
        f"{config.arena_size[0]} m x {config.arena_size[1]} m arena; use fewer or smaller "
        "obstacles, a smaller gap or motion_extent, or a larger arena"
    )


def _try_generate(config: GeneratorConfig, rng: np.random.Generator) -> Scenario | None:
    arena = config.arena
    body = pymunk.Body(body_type=pymunk.Body.STATIC)
    inner = (
        arena.x_min + config.min_gap,
        arena.y_min + config.min_gap,
        arena.x_max - config.min_gap,
        arena.y_max - config.min_gap,
    )
    obstacles: list[Obstacle] = []
    footprints: list[list[pymunk.Shape]] = []
    bbs = np.empty((config.n_static + config.n_dynamic, 4))
    largest = 0.5 * config.size_range[1] * math.sqrt(2.0)  # bounding radius of any draw
    field = GapField(inner, config.min_gap + largest)
    for index in range(config.n_dynamic + config.n_static):
        moving = index < config.n_dynamic
        for _ in range(config.placement_attempts):
            if moving:
                obstacle = draw_moving(config, inner, index, rng)
                if obstacle is None:
                    continue
                # Cheap bounds first (a little loose for orbits): most rejections are here.
                (x0, y0), (x1, y1) = swept_bounds(obstacle)
                if x0 < inner[0] or y0 < inner[1] or x1 > inner[2] or y1 > inner[3]:
                    continue
                shapes = swept_shapes(obstacle, body)
                bb = union_bounding_box(shapes)
                certain = False
            else:
                drawn = draw_static(config, inner, index, rng, field)
                if drawn is None:
                    continue
                obstacle, bb, certain = drawn
                shapes = swept_shapes(obstacle, body)
            if not certain:
                near = _near(bb, bbs[: len(footprints)], config.min_gap)
                neighbours = [shape for j in near for shape in footprints[j]]
                if neighbours and shapes_overlap(shapes, neighbours, config.min_gap):
                    continue
            bbs[len(footprints)] = bb
            obstacles.append(obstacle)
            footprints.append(shapes)
            field.add(obstacle)
            break
        else:
            return None
    clearance = config.robot_radius + config.clearance_margin
    grid = FreeSpaceGrid.build(arena, obstacles, clearance, config.grid_resolution)
    points = _draw_points(grid, config, rng)
    if points is None:
        return None
    start, goals = points
    # Moving obstacles were placed first; list the static ones first, as people read them.
    ordered = obstacles[config.n_dynamic :] + obstacles[: config.n_dynamic]
    return Scenario(
        arena=arena,
        obstacles=tuple(ordered),
        start=start,
        goals=goals,
        name="random",
        robot_radius=config.robot_radius,
        clearance_margin=config.clearance_margin,
    )


def _near(bb: tuple[float, float, float, float], bbs: np.ndarray, gap: float) -> list[int]:
    """Indices of the placed bounding boxes within ``gap`` of ``bb``."""
    return np.flatnonzero(
        (bbs[:, 0] <= bb[2] + gap)
        & (bbs[:, 2] >= bb[0] - gap)
        & (bbs[:, 1] <= bb[3] + gap)
        & (bbs[:, 3] >= bb[1] - gap)
    ).tolist()


def _draw_points(
    grid: FreeSpaceGrid, config: GeneratorConfig, rng: np.random.Generator
) -> tuple[tuple[float, float, float], tuple[tuple[float, float], ...]] | None:
    """Start pose and goals drawn uniformly from the cells of one component of the free
    grid, consecutive points ``min_goal_distance`` apart (None if that fails)."""
    labels = grid.labels.ravel()
    free_cells = np.flatnonzero(labels)
    if free_cells.size == 0:
        return None
    nx = grid.labels.shape[1]
    for _ in range(10):
        first = int(free_cells[int(rng.integers(free_cells.size))])
        members = np.flatnonzero(labels == labels[first])
        chosen = [first]
        for _ in range(config.n_goals):
            cell = _far_cell(grid, members, chosen[-1], config.min_goal_distance, rng)
            if cell is None:
                break
            chosen.append(cell)
        else:
            rows, cols = np.divmod(np.array(chosen), nx)
            # Jitter within a quarter cell keeps the clearance bound of FreeSpaceGrid.
            shifts = rng.uniform(-0.25, 0.25, (len(chosen), 2)) * (grid.dx, grid.dy)
            points = (grid.cell_centers(rows, cols) + shifts).tolist()
            heading = float(rng.uniform(-math.pi, math.pi))
            return (points[0][0], points[0][1], heading), tuple((p[0], p[1]) for p in points[1:])
    return None


def _far_cell(
    grid: FreeSpaceGrid,
    members: np.ndarray,
    previous: int,
    distance: float,
    rng: np.random.Generator,
) -> int | None:
    """A uniformly drawn cell of ``members`` at least ``distance`` [m] from ``previous``."""
    nx = grid.labels.shape[1]
    row, col = divmod(previous, nx)
    # Rejection sampling is O(1) when most cells qualify; the vectorized pass is the
    # same distribution when they do not.
    for _ in range(16):
        cell = int(members[int(rng.integers(members.size))])
        r, c = divmod(cell, nx)
        if math.hypot((r - row) * grid.dy, (c - col) * grid.dx) >= distance:
            return cell
    rows, cols = np.divmod(members, nx)
    far = members[np.hypot((rows - row) * grid.dy, (cols - col) * grid.dx) >= distance]
    return int(far[int(rng.integers(far.size))]) if far.size else None


# ---------------------------------------------------------------- scenario specs
def resolve_scenario(
    spec: str | os.PathLike[str] | Scenario | GeneratorConfig,
    rng: np.random.Generator | None = None,
    **generator_kwargs: Any,
) -> Scenario:
    """Turn a scenario spec into a :class:`Scenario`.

    Args:
        spec: a layout name (:data:`~zcbf_gym.envs.layouts.LAYOUT_NAMES`), ``"random"``
            (a fresh draw of :func:`generate_scenario`), a :class:`GeneratorConfig`, a
            :class:`Scenario` (returned as is), or a path to a ``.yaml``/``.yml``/``.json``
            file (:func:`~zcbf_gym.envs.scenario_io.load_scenario`).
        rng: randomness for ``"random"``/a config (required for those).
        generator_kwargs: :class:`GeneratorConfig` fields for ``"random"`` (e.g.
            ``n_static=20``); not allowed with the other specs.

    Raises:
        ValueError: unknown name, unknown generator keyword (named), kwargs with a spec
            that is not random, or an invalid file.
    """
    from zcbf_gym.envs.layouts import LAYOUT_NAMES, get_layout
    from zcbf_gym.envs.scenario_io import load_scenario

    if isinstance(spec, str) and spec == "random":
        unknown = sorted(set(generator_kwargs) - _CONFIG_FIELDS)
        if unknown:
            allowed = ", ".join(sorted(_CONFIG_FIELDS))
            raise ValueError(f"unknown generator settings {unknown} (allowed: {allowed})")
        spec = GeneratorConfig(**generator_kwargs)
    elif generator_kwargs:
        raise ValueError(
            f"generator settings {sorted(generator_kwargs)} only apply to spec 'random', "
            f"not to {spec!r}"
        )
    if isinstance(spec, GeneratorConfig):
        if rng is None:
            raise ValueError("a random scenario needs rng (a numpy.random.Generator)")
        return generate_scenario(spec, rng)
    if isinstance(spec, Scenario):
        return spec
    if isinstance(spec, str) and spec in LAYOUT_NAMES:
        return get_layout(spec)
    if isinstance(spec, os.PathLike) or (
        isinstance(spec, str) and spec.lower().endswith((".yaml", ".yml", ".json"))
    ):
        return load_scenario(spec)
    raise ValueError(
        f"unknown scenario {spec!r}: expected one of {', '.join(LAYOUT_NAMES)}, 'random', "
        "a Scenario, a GeneratorConfig, or a .yaml/.yml/.json path"
    )


_CONFIG_FIELDS = frozenset(f.name for f in fields(GeneratorConfig))
