"""Random obstacle draws for :mod:`zcbf_gym.envs.generator`: shapes, motions, centres.

Split from the generator so each module holds one concept: here, *what* a random
obstacle looks like and *where* a static one may go (:class:`GapField`); the generator
decides acceptance and solvability.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from zcbf_gym.envs.free_space import distance_bounds, swept_bounds
from zcbf_gym.envs.geometry import bounding_radius
from zcbf_gym.envs.scenario import (
    Bounce,
    Box,
    Circle,
    Motion,
    Obstacle,
    Orbit,
    Polygon,
    RandomWalk,
    Shape,
    Waypoints,
    body_half_extents,
)

if TYPE_CHECKING:
    from zcbf_gym.envs.generator import GeneratorConfig

SHAPE_KINDS = ("circle", "box", "polygon")


class GapField:
    """Distance bounds to the placed obstacles on a 0.1 m grid, to skip pymunk tests.

    ``lower``/``upper`` bound the distance [m] from each cell centre to the nearest
    placed footprint (:func:`~zcbf_gym.envs.free_space.distance_bounds`, exact except
    for orbits), kept within ``reach`` of each footprint (farther cells stay ``inf``,
    meaning "at least ``reach``"). A new centre ``p`` lies within ``h`` (half a cell
    diagonal) of its cell centre, so a candidate with inscribed radius ``r`` and
    bounding radius ``R`` about its origin (which it contains)

    - certainly violates the gap if ``upper + h < gap + r``: such cells are never drawn;
    - certainly keeps it if ``lower - h > gap + R``: accepted without pymunk.

    Only candidates between the two go to ``shapes_overlap``. This is rejection
    sampling with the certain outcomes decided early: what is accepted does not change.
    """

    def __init__(self, inner: tuple[float, float, float, float], reach: float) -> None:
        x0, y0, x1, y1 = inner
        nx = max(1, math.ceil((x1 - x0) / 0.1))
        ny = max(1, math.ceil((y1 - y0) / 0.1))
        self.dx, self.dy = (x1 - x0) / nx, (y1 - y0) / ny
        self.xs = x0 + (np.arange(nx) + 0.5) * self.dx
        self.ys = y0 + (np.arange(ny) + 0.5) * self.dy
        self.lower = np.full((ny, nx), np.inf)
        self.upper = np.full((ny, nx), np.inf)
        self.half_diagonal = 0.5 * math.hypot(self.dx, self.dy)
        self.reach = reach + self.half_diagonal

    def add(self, obstacle: Obstacle) -> None:
        (lx, ly), (hx, hy) = swept_bounds(obstacle)
        reach = self.reach
        c0, c1 = np.searchsorted(self.xs, (lx - reach, hx + reach))
        r0, r1 = np.searchsorted(self.ys, (ly - reach, hy + reach))
        if c0 >= c1 or r0 >= r1:
            return
        lower, upper = distance_bounds(obstacle, self.xs[None, c0:c1], self.ys[r0:r1, None])
        np.minimum(self.lower[r0:r1, c0:c1], lower, out=self.lower[r0:r1, c0:c1])
        np.minimum(self.upper[r0:r1, c0:c1], upper, out=self.upper[r0:r1, c0:c1])

    def sample(self, rng: np.random.Generator, threshold: float) -> tuple[int, float, float] | None:
        """A cell (flat index) and a uniform point in it, among cells with
        ``upper + h >= threshold``."""
        open_cells = np.flatnonzero(self.upper >= threshold - self.half_diagonal)
        if open_cells.size == 0:
            return None
        cell = int(open_cells[int(rng.integers(open_cells.size))])
        row, col = divmod(cell, self.xs.size)
        jitter_x, jitter_y = rng.uniform(-0.5, 0.5, 2).tolist()
        return (
            cell,
            float(self.xs[col] + jitter_x * self.dx),
            float(self.ys[row] + jitter_y * self.dy),
        )

    def certainly_clear(self, cell: int, threshold: float) -> bool:
        return bool(self.lower.flat[cell] - self.half_diagonal > threshold)


def _pick(kinds: tuple[Any, ...], weights: tuple[float, ...], rng: np.random.Generator) -> Any:
    # Cheaper than rng.choice(p=...), which validates p on every call.
    threshold = float(rng.random()) * sum(weights)
    total = 0.0
    for kind, weight in zip(kinds, weights, strict=True):
        total += weight
        if threshold < total:
            return kind
    return next(k for k, w in zip(reversed(kinds), reversed(weights), strict=True) if w > 0)


def _draw_shape(config: GeneratorConfig, rng: np.random.Generator) -> tuple[Shape, float]:
    """A shape and its orientation [rad]."""
    kind = _pick(SHAPE_KINDS, config.shape_mix, rng)
    low, high = config.size_range
    if kind == "circle":
        return Circle(radius=0.5 * float(rng.uniform(low, high))), 0.0
    angle = float(rng.uniform(-math.pi, math.pi))
    if kind == "box":
        return Box(width=float(rng.uniform(low, high)), height=float(rng.uniform(low, high))), angle
    count = int(rng.integers(3, 7))
    spacing = 2.0 * math.pi / count
    # Jitter of at most 0.2 spacing keeps the angles increasing (a convex CCW polygon) and
    # every gap below 180 degrees (the polygon contains its origin, see _CentreSampler).
    angles = spacing * np.arange(count) + rng.uniform(-0.2, 0.2, count) * spacing
    radius = 0.5 * float(rng.uniform(low, high))
    vertices = tuple((radius * math.cos(a), radius * math.sin(a)) for a in angles.tolist())
    return Polygon(vertices=vertices), angle


def draw_static(
    config: GeneratorConfig,
    inner: tuple[float, float, float, float],
    index: int,
    rng: np.random.Generator,
    field: GapField,
) -> tuple[Obstacle, tuple[float, float, float, float], bool] | None:
    """A static candidate, its bounding box, and whether it is certainly clear."""
    shape, angle = _draw_shape(config, rng)
    drawn = field.sample(rng, config.min_gap + _inscribed_radius(shape))
    if drawn is None:
        return None
    cell, x, y = drawn
    hx, hy = body_half_extents(shape, angle)
    if x - hx < inner[0] or x + hx > inner[2] or y - hy < inner[1] or y + hy > inner[3]:
        return None
    obstacle = Obstacle(shape, (x, y), angle, name=f"static{index - config.n_dynamic}")
    certain = field.certainly_clear(cell, config.min_gap + bounding_radius(shape))
    return obstacle, (x - hx, y - hy, x + hx, y + hy), certain


def _inscribed_radius(shape: Shape) -> float:
    """Radius [m] of the largest disc about the body origin inside the shape."""
    if isinstance(shape, Circle):
        return shape.radius
    if isinstance(shape, Box):
        return 0.5 * min(shape.width, shape.height)
    vertices = shape.vertices
    return max(
        0.0,
        min(
            (ay * (bx - ax) - ax * (by - ay)) / -math.hypot(bx - ax, by - ay)
            for (ax, ay), (bx, by) in zip(vertices, vertices[1:] + vertices[:1], strict=True)
        ),
    )


def draw_moving(
    config: GeneratorConfig,
    inner: tuple[float, float, float, float],
    index: int,
    rng: np.random.Generator,
) -> Obstacle | None:
    """A moving candidate inside ``inner`` where its motion allows (the generator checks
    waypoint and orbit paths against ``inner``), or None if the body cannot fit."""
    shape, angle = _draw_shape(config, rng)
    half_extents = body_half_extents(shape, angle)
    kind = _pick(GENERATED_MOTIONS, config.motion_mix, rng)
    speed = float(rng.uniform(*config.speed_range))
    extent = float(rng.uniform(*config.motion_extent))
    heading = float(rng.uniform(-math.pi, math.pi))
    drawn = _MOTION_DRAWS[kind](kind, half_extents, inner, speed, extent, heading, rng)
    if drawn is None:
        return None
    position, motion = drawn
    return Obstacle(shape, position, angle, motion, f"moving{index}")


Draw = tuple[tuple[float, float], Motion] | None


def _draw_in_region(
    kind: type[Motion],
    half_extents: tuple[float, float],
    inner: tuple[float, float, float, float],
    speed: float,
    extent: float,
    heading: float,
    rng: np.random.Generator,
) -> Draw:
    """A Bounce or RandomWalk region of room ``extent`` beyond the body, and a start in it."""
    hx, hy = half_extents
    if kind is Bounce:
        # Room along the velocity's axes, with a little slack across it.
        travel = (
            max(extent * abs(math.cos(heading)), 0.1),
            max(extent * abs(math.sin(heading)), 0.1),
        )
    else:
        travel = (extent / math.sqrt(2.0),) * 2
    width, height = 2 * hx + travel[0], 2 * hy + travel[1]
    if inner[2] - inner[0] <= width or inner[3] - inner[1] <= height:
        return None
    rx = float(rng.uniform(inner[0], inner[2] - width))
    ry = float(rng.uniform(inner[1], inner[3] - height))
    region = (rx, ry, rx + width, ry + height)
    u, v = rng.uniform(0.05, 0.95, 2).tolist()
    position = (rx + hx + u * travel[0], ry + hy + v * travel[1])
    if kind is Bounce:
        return position, Bounce((speed * math.cos(heading), speed * math.sin(heading)), region)
    return position, RandomWalk(speed=speed, region=region)


def _draw_waypoints(
    kind: type[Motion],
    half_extents: tuple[float, float],
    inner: tuple[float, float, float, float],
    speed: float,
    extent: float,
    heading: float,
    rng: np.random.Generator,
) -> Draw:
    """One or two legs of total length ``extent``, turning by 60-120 degrees."""
    x = float(rng.uniform(inner[0], inner[2]))
    y = float(rng.uniform(inner[1], inner[3]))
    legs = 1 + int(rng.integers(0, 2))
    points = []
    px, py, direction = x, y, heading
    for _ in range(legs):
        px += extent / legs * math.cos(direction)
        py += extent / legs * math.sin(direction)
        points.append((px, py))
        direction += float(rng.choice((-1.0, 1.0)) * rng.uniform(math.pi / 3, 2 * math.pi / 3))
    return (x, y), Waypoints(points=tuple(points), speed=speed)


def _draw_orbit(
    kind: type[Motion],
    half_extents: tuple[float, float],
    inner: tuple[float, float, float, float],
    speed: float,
    extent: float,
    heading: float,
    rng: np.random.Generator,
) -> Draw:
    """An orbit of diameter ``extent`` through a uniform start, either way round."""
    x = float(rng.uniform(inner[0], inner[2]))
    y = float(rng.uniform(inner[1], inner[3]))
    radius = 0.5 * extent
    center = (x - radius * math.cos(heading), y - radius * math.sin(heading))
    sign = float(rng.choice((-1.0, 1.0)))
    return (x, y), Orbit(center=center, angular_speed=sign * speed / radius)


GENERATED_MOTIONS: tuple[type[Motion], ...] = (Bounce, Waypoints, Orbit, RandomWalk)
"""The motion kinds the generator draws, in the order of ``GeneratorConfig.motion_mix``
(kinds registered later are not drawn: the generator has no distribution for them)."""
MOTION_KINDS = tuple(kind.name for kind in GENERATED_MOTIONS)
_MOTION_DRAWS = {
    Bounce: _draw_in_region,
    RandomWalk: _draw_in_region,
    Waypoints: _draw_waypoints,
    Orbit: _draw_orbit,
}
