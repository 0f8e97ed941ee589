"""Random valid scenarios shared by the world, lidar and perception tests.

Every obstacle's whole swept area stays inside its own grid cell, so the scenarios are
valid by construction whatever the seed.
"""

from __future__ import annotations

import math

import numpy as np

from zcbf_gym.envs.geometry import bounding_radius
from zcbf_gym.envs.scenario import (
    Arena,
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


def random_shape(rng: np.random.Generator, size: float):
    kind = rng.integers(3)
    if kind == 0:
        return Circle(float(rng.uniform(0.3, 1.0) * size))
    if kind == 1:
        return Box(float(rng.uniform(0.4, 1.4) * size), float(rng.uniform(0.4, 1.4) * size))
    angles = np.sort(rng.uniform(0, 2 * math.pi, int(rng.integers(3, 8))))
    angles = np.unique(np.round(angles, 3))
    if len(angles) < 3:
        angles = np.array([0.0, 2.0, 4.0])
    radius = rng.uniform(0.5, 1.0) * size
    return Polygon(tuple((radius * math.cos(a), radius * math.sin(a)) for a in angles))


def cell_obstacle(rng: np.random.Generator, x0: float, y0: float, cell: float, motion: str):
    """An obstacle whose whole swept area stays inside the cell [x0, x0+cell]^2."""
    shape = random_shape(rng, 0.25 * cell)
    angle = float(rng.uniform(-math.pi, math.pi))
    rb = bounding_radius(shape)
    inset = 0.05 * cell
    lo, hi = np.array([x0, y0]) + inset + rb, np.array([x0, y0]) + cell - inset - rb
    position = tuple(float(v) for v in rng.uniform(lo, hi))
    region = (x0 + inset, y0 + inset, x0 + cell - inset, y0 + cell - inset)
    if motion == "static":
        return Obstacle(shape, position, angle)
    if motion == "bounce":
        velocity = tuple(float(v) for v in rng.uniform(-0.4, 0.4, 2))
        return Obstacle(shape, position, angle, Bounce(velocity, region))
    if motion == "walk":
        walk = RandomWalk(float(rng.uniform(0.1, 0.4)), region, float(rng.uniform(0.2, 2.0)))
        return Obstacle(shape, position, angle, walk)
    if motion == "waypoints":
        points = tuple(tuple(float(v) for v in rng.uniform(lo, hi)) for _ in range(3))
        return Obstacle(shape, position, angle, Waypoints(points, float(rng.uniform(0.1, 0.5))))
    centre = np.array([x0, y0]) + 0.5 * cell
    radius = rng.uniform(0.2, 0.9) * (0.5 * cell - inset - rb - 0.02 * cell)
    phase = rng.uniform(0, 2 * math.pi)
    position = tuple(
        float(v) for v in centre + radius * np.array([math.cos(phase), math.sin(phase)])
    )
    rate = float(rng.choice([-1, 1]) * rng.uniform(0.2, 1.0))
    return Obstacle(shape, position, angle, Orbit(tuple(float(v) for v in centre), rate))


def grid_scenario(
    seed: int, columns: int = 5, rows: int = 4, cell: float = 2.0, moving: int = 5
) -> Scenario:
    """A valid random scenario: one obstacle per grid cell, two free cells (start, goal)."""
    rng = np.random.default_rng(seed)
    cells = [(c, r) for r in range(rows) for c in range(columns)]
    free = {cells[0], cells[-1]}
    kinds = ["bounce", "walk", "waypoints", "orbit"]
    occupied = [c for c in cells if c not in free]
    moving_cells = set(rng.permutation(len(occupied))[:moving].tolist())
    obstacles = []
    for k, (c, r) in enumerate(occupied):
        kind = kinds[k % 4] if k in moving_cells else "static"
        obstacles.append(cell_obstacle(rng, c * cell, r * cell, cell, kind))
    start = (0.5 * cell, 0.5 * cell, float(rng.uniform(-math.pi, math.pi)))
    goal = ((columns - 0.5) * cell, (rows - 0.5) * cell)
    return Scenario(Arena(0.0, 0.0, columns * cell, rows * cell), tuple(obstacles), start, (goal,))
