"""Whole-scenario geometry checks: obstacles in the arena and disjoint, start and goals clear.

Moving obstacles count with everything they can ever sweep (their motion's swept shapes),
so a valid scenario can never produce an overlap while it runs; a motion may check its own
parameters against the arena too (:meth:`~zcbf_gym.envs.motion_base.Motion.check_arena`).
Errors name the entries.
:func:`warn_if_unreachable` adds the generator's connectivity test for hand-written files.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING

import pymunk

from zcbf_gym.envs.free_space import MAX_GRID_CELLS, FreeSpaceGrid, grid_cells
from zcbf_gym.envs.geometry import (
    point_clearance,
    shapes_overlap,
    swept_shapes,
    union_bounding_box,
)

if TYPE_CHECKING:
    from zcbf_gym.envs.scenario import Obstacle, Region, Scenario


def check_scenario_geometry(scenario: Scenario) -> None:
    """Obstacles inside the arena and disjoint; start and goals clear. Named errors."""
    body = pymunk.Body(body_type=pymunk.Body.STATIC)
    arena = scenario.arena
    footprints = []
    bbs = []
    for i, obstacle in enumerate(scenario.obstacles):
        if obstacle.motion is not None:
            obstacle.motion.check_arena(obstacle.label(i), arena.bounds)
        shapes = swept_shapes(obstacle, body)
        bb = union_bounding_box(shapes)
        if bb[0] < arena.x_min or bb[1] < arena.y_min or bb[2] > arena.x_max or bb[3] > arena.y_max:
            what = "swept area" if obstacle.is_moving else "body"
            raise ValueError(
                f"{obstacle.label(i)}: {what} (bounding box {tuple(round(v, 4) for v in bb)}) "
                f"leaves the arena {arena.bounds}"
            )
        footprints.append(shapes)
        bbs.append(bb)
    # Sort-and-sweep on x: only pairs whose bounding boxes overlap reach pymunk.
    order = sorted(range(len(bbs)), key=lambda k: bbs[k][0])
    for rank, i in enumerate(order):
        for j in order[rank + 1 :]:
            if bbs[j][0] > bbs[i][2]:
                break
            if bbs[j][1] > bbs[i][3] or bbs[i][1] > bbs[j][3]:
                continue
            if shapes_overlap(footprints[i], footprints[j]):
                a, b = sorted((i, j))
                raise ValueError(
                    f"{scenario.obstacles[a].label(a)} overlaps {scenario.obstacles[b].label(b)}"
                    f"{_swept_note(scenario.obstacles[a], scenario.obstacles[b])}"
                )
    points = [("start", scenario.start[:2])]
    points += [(f"goals[{k}]", goal) for k, goal in enumerate(scenario.goals)]
    for label, point in points:
        _check_point_clear(scenario, label, point, footprints, bbs)


def _swept_note(a: Obstacle, b: Obstacle) -> str:
    if a.is_moving or b.is_moving:
        return " (moving obstacles count with their whole swept area)"
    return ""


def _check_point_clear(
    scenario: Scenario,
    label: str,
    point: Sequence[float],
    footprints: Sequence[Sequence[pymunk.Shape]],
    bbs: Sequence[Region],
) -> None:
    arena = scenario.arena
    need = scenario.clearance
    x, y = float(point[0]), float(point[1])
    wall = min(x - arena.x_min, arena.x_max - x, y - arena.y_min, arena.y_max - y)
    if wall < need:
        where = "outside the arena" if wall < 0.0 else f"{wall:.3f} m from the arena wall"
        raise ValueError(
            f"{label} {(x, y)} is {where}; needs >= {need:.3f} m (robot_radius + clearance_margin)"
        )
    for i, (shapes, bb) in enumerate(zip(footprints, bbs, strict=True)):
        if x < bb[0] - need or x > bb[2] + need or y < bb[1] - need or y > bb[3] + need:
            continue
        clearance = point_clearance(shapes, (x, y))
        if clearance < need:
            obstacle = scenario.obstacles[i]
            what = "swept area of " if obstacle.is_moving else ""
            where = "inside" if clearance < 0.0 else f"{clearance:.3f} m from"
            raise ValueError(
                f"{label} {(x, y)} is {where} the {what}{obstacle.label(i)}; needs >= "
                f"{need:.3f} m (robot_radius + clearance_margin)"
            )


class UnreachableGoalWarning(UserWarning):
    """A scenario's goal is not connected to its start on the free-space grid."""


REACHABILITY_RESOLUTION = 0.05
"""Cell size [m] of the reachability check, the generator's default grid; an arena too
large for :data:`~zcbf_gym.envs.free_space.MAX_GRID_CELLS` such cells is checked on a
coarser grid."""


def unreachable_goals(scenario: Scenario) -> list[int]:
    """Indices of the goals whose grid cell is not in the start's connected component.

    The grid (:class:`~zcbf_gym.envs.free_space.FreeSpaceGrid`, the generator's test) is
    conservative: moving obstacles block their whole swept area and passages less than
    one cell wider than the robot disc may read as closed. So a goal listed here may be
    reachable by waiting for a moving obstacle or through a very tight gap; one not
    listed is certainly reachable around the static obstacles and swept areas.
    """
    arena = scenario.arena
    resolution = REACHABILITY_RESOLUTION
    while grid_cells(arena, resolution) > MAX_GRID_CELLS:  # ceil() may need a second step
        resolution = max(resolution * 1.01, math.sqrt(arena.width * arena.height / MAX_GRID_CELLS))
    grid = FreeSpaceGrid.of_scenario(scenario, resolution)

    def components(point: Sequence[float]) -> set[int]:
        # A valid start or goal may sit in a cell the padded grid calls occupied (it
        # needs half a cell more clearance): its neighbours' components count too.
        row, col = grid.cell_of(point)
        window = grid.labels[max(row - 1, 0) : row + 2, max(col - 1, 0) : col + 2]
        return set(window[window > 0].tolist())

    start = components(scenario.start[:2])
    return [k for k, goal in enumerate(scenario.goals) if not start & components(goal)]


def warn_if_unreachable(scenario: Scenario, source: str) -> None:
    """Warn (:class:`UnreachableGoalWarning`) naming ``source`` and every unreachable goal."""
    missing = unreachable_goals(scenario)
    if missing:
        names = ", ".join(f"goals[{k}] {scenario.goals[k]}" for k in missing)
        warnings.warn(
            f"{source}: {names} not connected to the start {scenario.start[:2]} for a robot "
            f"disc of {scenario.clearance:.3f} m (robot_radius + clearance_margin) that "
            "keeps out of every moving obstacle's swept area; an episode may never reach "
            "it (see zcbf_gym.envs.scenario_checks.unreachable_goals)",
            UnreachableGoalWarning,
            stacklevel=3,
        )
