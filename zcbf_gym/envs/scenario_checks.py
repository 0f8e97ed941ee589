"""Whole-scenario geometry checks: obstacles in the arena and disjoint, start and goals clear.

Moving obstacles count with everything they can ever sweep (their motion's swept shapes),
so a valid scenario can never produce an overlap while it runs. Errors name the entries.
"""

from __future__ import annotations

from collections.abc import Sequence

import pymunk

from zcbf_gym.envs.geometry import (
    point_clearance,
    shapes_overlap,
    swept_shapes,
    union_bounding_box,
)
from zcbf_gym.envs.scenario import Bounce, Obstacle, RandomWalk, Region, Scenario


def check_scenario_geometry(scenario: Scenario) -> None:
    """Obstacles inside the arena and disjoint; start and goals clear. Named errors."""
    body = pymunk.Body(body_type=pymunk.Body.STATIC)
    arena = scenario.arena
    footprints = []
    bbs = []
    for i, obstacle in enumerate(scenario.obstacles):
        motion = obstacle.motion
        if isinstance(motion, (Bounce, RandomWalk)):
            x0, y0, x1, y1 = motion.region
            if x0 < arena.x_min or y0 < arena.y_min or x1 > arena.x_max or y1 > arena.y_max:
                raise ValueError(
                    f"{obstacle.label(i)}: motion region {motion.region} leaves the arena "
                    f"{arena.bounds}"
                )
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
