"""What the random scenario generator draws: :class:`GeneratorConfig` and its bounds.

Split from :mod:`zcbf_gym.envs.generator` (which re-exports everything here) so that the
checks of the settings, and the caps that keep a request from exhausting memory
(:data:`MAX_ARENA_SIDE`, :data:`~zcbf_gym.envs.free_space.MAX_GRID_CELLS`,
:data:`MAX_OBSTACLES`, ...), sit in one place.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from zcbf_gym.common.validation import (
    NON_NEGATIVE,
    POSITIVE,
    check_known_keys,
    check_reals,
    check_typed_fields,
)
from zcbf_gym.envs.free_space import MAX_GRID_CELLS, grid_cells
from zcbf_gym.envs.obstacle_draws import MOTION_KINDS, SHAPE_KINDS
from zcbf_gym.envs.scenario import MAX_OBSTACLE_SPEED, Arena


def _weights(name: str, value: Any, kinds: tuple[str, ...]) -> tuple[float, ...]:
    if isinstance(value, Mapping):
        check_known_keys("GeneratorConfig", name, value, kinds)
        value = [value.get(kind, 0.0) for kind in kinds]
    weights = check_reals("GeneratorConfig", name, value, len(kinds), low=0.0)
    if sum(weights) <= 0.0:
        raise ValueError(
            f"GeneratorConfig.{name} weights {kinds} must have a positive sum, got {weights}"
        )
    return weights


MAX_ARENA_SIDE = 100.0
"""Largest arena width or height [m] of a random scenario (its grids grow with the area)."""
MAX_OBSTACLES = 1000
"""Most obstacles (static + moving) per random scenario: placement is quadratic in them."""
MAX_GOALS = 100
MAX_ATTEMPTS = 10_000
"""Most ``max_attempts`` / ``placement_attempts``: beyond this a config is too crowded."""
INT_BOUNDS: dict[str, Mapping[str, Any]] = {
    "n_static": {"low": 0, "high": MAX_OBSTACLES},
    "n_dynamic": {"low": 0, "high": MAX_OBSTACLES},
    "n_goals": {"low": 1, "high": MAX_GOALS},
    "max_attempts": {"low": 1, "high": MAX_ATTEMPTS},
    "placement_attempts": {"low": 1, "high": MAX_ATTEMPTS},
}
"""Bounds of GeneratorConfig's int fields."""
REAL_BOUNDS: dict[str, Mapping[str, Any]] = {
    "min_gap": NON_NEGATIVE,
    "min_goal_distance": NON_NEGATIVE,
    "robot_radius": POSITIVE,
    "clearance_margin": NON_NEGATIVE,
    "grid_resolution": POSITIVE,
}
"""Bounds of GeneratorConfig's real fields (all finite)."""


def _range(name: str, value: Any, upper: float = math.inf) -> tuple[float, float]:
    low, high = check_reals("GeneratorConfig", name, value, 2)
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
        motion_mix: relative weights of ``(bounce, waypoints, orbit, random_walk)`` (the
            built-in kinds, :data:`~zcbf_gym.envs.obstacle_draws.GENERATED_MOTIONS`); a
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
        arena = check_reals(
            "GeneratorConfig",
            "arena_size",
            self.arena_size,
            2,
            low=0.0,
            high=MAX_ARENA_SIDE,
            low_inclusive=False,
        )
        set_(self, "arena_size", arena)
        set_(self, "shape_mix", _weights("shape_mix", self.shape_mix, SHAPE_KINDS))
        set_(self, "motion_mix", _weights("motion_mix", self.motion_mix, MOTION_KINDS))
        set_(self, "size_range", _range("size_range", self.size_range))
        set_(self, "speed_range", _range("speed_range", self.speed_range, MAX_OBSTACLE_SPEED))
        set_(self, "motion_extent", _range("motion_extent", self.motion_extent))
        check_typed_fields(self, {**INT_BOUNDS, **REAL_BOUNDS})
        if self.n_static + self.n_dynamic > MAX_OBSTACLES:
            raise ValueError(
                f"GeneratorConfig.n_static + n_dynamic must be <= {MAX_OBSTACLES}, got "
                f"{self.n_static} + {self.n_dynamic}"
            )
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
