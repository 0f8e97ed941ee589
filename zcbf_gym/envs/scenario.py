"""Typed scenario descriptions: arena, obstacles (shape, pose, motion), start and goals.

All lengths are metres, angles radians, speeds m/s and rad/s, in the world frame
(x right, y up, counter-clockwise angles). A scenario is a frozen value: build it in
code, load it from YAML/JSON (:func:`load_scenario`), or draw it from the seeded
generator (:mod:`zcbf_gym.envs.generator`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

Vec2 = tuple[float, float]


@dataclass(frozen=True)
class Arena:
    """Axis-aligned rectangular arena enclosed by walls (the walls lie on its edges)."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float


# ---------------------------------------------------------------- shapes (body frame)
@dataclass(frozen=True)
class Circle:
    """A disc of ``radius`` [m] centred on the obstacle position."""

    radius: float


@dataclass(frozen=True)
class Box:
    """A rectangle of side lengths ``width`` (body x) and ``height`` (body y) [m]."""

    width: float
    height: float


@dataclass(frozen=True)
class Polygon:
    """A convex polygon; ``vertices`` [m] in the body frame, counter-clockwise."""

    vertices: tuple[Vec2, ...]


Shape = Circle | Box | Polygon


# ---------------------------------------------------------------- motions
@dataclass(frozen=True)
class Bounce:
    """Constant ``velocity`` [m/s], reflecting off the edges of ``region``.

    ``region = (x_min, y_min, x_max, y_max)`` bounds the obstacle's whole body: the
    body's axis-aligned bounding box never leaves it.
    """

    velocity: Vec2
    region: tuple[float, float, float, float]


@dataclass(frozen=True)
class Waypoints:
    """Back and forth along the polyline ``position -> points[0] -> ... -> points[-1]``.

    The centre moves at ``speed`` [m/s] and reverses at both ends.
    """

    points: tuple[Vec2, ...]
    speed: float


@dataclass(frozen=True)
class Orbit:
    """Circular orbit of the centre about ``center`` at ``angular_speed`` [rad/s].

    The radius is the distance from ``center`` to the obstacle's initial position; the
    body keeps its orientation (it translates, it does not spin).
    """

    center: Vec2
    angular_speed: float


@dataclass(frozen=True)
class RandomWalk:
    """Bounded random walk: constant ``speed`` [m/s], heading diffusing with
    ``heading_noise`` [rad/sqrt(s)], reflecting off the edges of ``region`` (which bounds
    the whole body, as for :class:`Bounce`). Its randomness comes from the env's seed.
    """

    speed: float
    region: tuple[float, float, float, float]
    heading_noise: float = 1.0


Motion = Bounce | Waypoints | Orbit | RandomWalk


@dataclass(frozen=True)
class Obstacle:
    """An obstacle: ``shape`` placed at ``position`` [m] with orientation ``angle`` [rad].

    ``motion=None`` makes it static; otherwise it is a kinematic body following the
    motion from this initial pose.
    """

    shape: Shape
    position: Vec2
    angle: float = 0.0
    motion: Motion | None = None
    name: str = ""

    @property
    def is_moving(self) -> bool:
        return self.motion is not None


@dataclass(frozen=True)
class Scenario:
    """A navigation task: the robot starts at ``start = (x, y, theta)`` and must visit
    ``goals`` in order."""

    arena: Arena
    obstacles: tuple[Obstacle, ...]
    start: tuple[float, float, float]
    goals: tuple[Vec2, ...]
    name: str = ""
    description: str = field(default="", compare=False)
