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
import os
from dataclasses import fields
from typing import Any

import numpy as np
import pymunk

from zcbf_gym.common.validation import check_instance
from zcbf_gym.envs.free_space import MAX_GRID_CELLS, FreeSpaceGrid, swept_bounds
from zcbf_gym.envs.generator_config import (
    MAX_ARENA_SIDE,
    MAX_ATTEMPTS,
    MAX_GOALS,
    MAX_OBSTACLES,
    GeneratorConfig,
)
from zcbf_gym.envs.geometry import shapes_overlap, swept_shapes, union_bounding_box
from zcbf_gym.envs.obstacle_draws import GapField, draw_moving, draw_static
from zcbf_gym.envs.scenario import Obstacle, Scenario

__all__ = [
    "MAX_ARENA_SIDE",
    "MAX_ATTEMPTS",
    "MAX_GOALS",
    "MAX_GRID_CELLS",
    "MAX_OBSTACLES",
    "GenerationError",
    "GeneratorConfig",
    "generate_scenario",
    "resolve_scenario",
]


class GenerationError(ValueError):
    """The generator found no valid scenario within its retry budget (config too crowded)."""


# ---------------------------------------------------------------- sampling
def generate_scenario(config: GeneratorConfig, rng: np.random.Generator) -> Scenario:
    """Draw a valid, solvable scenario (see the module docstring).

    Args:
        config: what to draw.
        rng: the only source of randomness; the same state gives the same scenario.

    Raises:
        GenerationError: no valid scenario in ``config.max_attempts`` draws.
    """
    check_instance("", "config", config, GeneratorConfig)
    check_instance("", "rng", rng, np.random.Generator)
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
