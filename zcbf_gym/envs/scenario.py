"""Typed scenario descriptions: arena, obstacles (shape, pose, motion), start and goals.

All lengths are metres, angles radians, speeds m/s and rad/s, in the world frame
(x right, y up, counter-clockwise angles). A scenario is a frozen, hashable value: build
it in code (lists are accepted and converted to tuples), load it from YAML/JSON
(:func:`zcbf_gym.envs.scenario_io.load_scenario`), or draw it from the seeded generator
(:mod:`zcbf_gym.envs.generator`).

Every value validates itself in ``__post_init__`` so that an env never runs an
impossible task: shapes and motions check their own parameters, :class:`Obstacle` checks
that its body fits its motion, and :class:`Scenario` checks the geometry as a whole
(obstacles inside the arena and not overlapping each other, where a moving obstacle
counts with the whole area it can ever sweep; start and goals inside the arena and at
least ``robot_radius + clearance_margin`` away from walls, obstacles and swept areas).
Errors are ``ValueError``/``TypeError`` naming the offending entry, e.g.
``"obstacles[3] (name 'crate') overlaps obstacles[5]"``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Any

from zcbf_gym.common.reals import as_float
from zcbf_gym.common.validation import (
    POSITIVE,
    check_instance,
    check_real,
    check_reals,
    check_sequence,
    check_str,
)

Vec2 = tuple[float, float]
Region = tuple[float, float, float, float]

MAX_OBSTACLE_SPEED = 5.0
"""Fastest a moving obstacle's centre may go [m/s]: a running person, 20 times the
TurtleBot3's top speed. Faster ones cross the LiDAR's range between two scans, so no
filter could react; such a value is a typo (say cm/s for m/s)."""


# ---------------------------------------------------------------- conversion helpers
def _real(owner: str, name: str, value: Any, *, finite: bool = True) -> float:
    """``value`` as a float; TypeError for non-numbers (and bools), ValueError for inf/NaN."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{owner}.{name} must be a real number, got {value!r}")
    result = as_float(value)
    if finite and not math.isfinite(result):
        raise ValueError(f"{owner}.{name} must be finite, got {result}")
    return result


def _positive(owner: str, name: str, value: Any) -> float:
    result = _real(owner, name, value)
    if result <= 0.0:
        raise ValueError(f"{owner}.{name} must be > 0, got {result}")
    return result


def _speed(owner: str, name: str, value: float) -> float:
    """``value`` [m/s] if at most :data:`MAX_OBSTACLE_SPEED`, else a ValueError naming it."""
    if abs(value) > MAX_OBSTACLE_SPEED:
        raise ValueError(
            f"{owner}.{name} must be at most {MAX_OBSTACLE_SPEED} m/s in magnitude, got {value}"
        )
    return value


def _vector(owner: str, name: str, value: Any, size: int) -> tuple[float, ...]:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise TypeError(f"{owner}.{name} must be a sequence of {size} numbers, got {value!r}")
    if len(value) != size:
        raise ValueError(f"{owner}.{name} must have {size} entries, got {len(value)}")
    return tuple(_real(owner, f"{name}[{i}]", v) for i, v in enumerate(value))


def _points(owner: str, name: str, value: Any, min_count: int) -> tuple[Vec2, ...]:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise TypeError(f"{owner}.{name} must be a sequence of (x, y) points, got {value!r}")
    if len(value) < min_count:
        raise ValueError(f"{owner}.{name} needs at least {min_count} points, got {len(value)}")
    return tuple(_vector(owner, f"{name}[{i}]", p, 2) for i, p in enumerate(value))  # type: ignore[misc]


def _region(owner: str, name: str, value: Any) -> Region:
    x_min, y_min, x_max, y_max = _vector(owner, name, value, 4)
    if not (x_min < x_max and y_min < y_max):
        raise ValueError(
            f"{owner}.{name} = (x_min, y_min, x_max, y_max) must have x_min < x_max and "
            f"y_min < y_max, got {(x_min, y_min, x_max, y_max)}"
        )
    return (x_min, y_min, x_max, y_max)


def _set(obj: object, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


def _point_tuple(owner: str, name: str, value: Any, min_count: int) -> tuple[Vec2, ...]:
    """``value``, at least ``min_count`` points ``(x, y)`` [m], as a tuple of float pairs."""
    points = check_sequence(owner, name, value, min_len=min_count)
    return tuple(check_reals(owner, f"{name}[{i}]", p, 2) for i, p in enumerate(points))  # type: ignore[misc]


@dataclass(frozen=True)
class Arena:
    """Axis-aligned rectangular arena enclosed by walls (the walls lie on its edges) [m]."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float

    def __post_init__(self) -> None:
        for name in ("x_min", "y_min", "x_max", "y_max"):
            _set(self, name, check_real("Arena", name, getattr(self, name)))
        if self.x_max <= self.x_min or self.y_max <= self.y_min:
            raise ValueError(f"Arena must have x_min < x_max and y_min < y_max, got {self.bounds}")

    @property
    def bounds(self) -> Region:
        """``(x_min, y_min, x_max, y_max)`` [m]."""
        return (self.x_min, self.y_min, self.x_max, self.y_max)

    @property
    def width(self) -> float:
        return self.x_max - self.x_min

    @property
    def height(self) -> float:
        return self.y_max - self.y_min


# ---------------------------------------------------------------- shapes (body frame)
@dataclass(frozen=True)
class Circle:
    """A disc of ``radius`` [m] (> 0) centred on the obstacle position."""

    radius: float

    def __post_init__(self) -> None:
        _set(self, "radius", check_real("Circle", "radius", self.radius, **POSITIVE))


@dataclass(frozen=True)
class Box:
    """A rectangle of side lengths ``width`` (body x) and ``height`` (body y) [m], both > 0,
    centred on the obstacle position."""

    width: float
    height: float

    def __post_init__(self) -> None:
        _set(self, "width", check_real("Box", "width", self.width, **POSITIVE))
        _set(self, "height", check_real("Box", "height", self.height, **POSITIVE))


@dataclass(frozen=True)
class Polygon:
    """A convex polygon; ``vertices`` [m] in the body frame, counter-clockwise, >= 3 of
    them, no three consecutive ones collinear (the body origin is the obstacle position)."""

    vertices: tuple[Vec2, ...]

    def __post_init__(self) -> None:
        vertices = _point_tuple("Polygon", "vertices", self.vertices, 3)
        _set(self, "vertices", vertices)
        total_turn = 0.0
        for i in range(len(vertices)):
            (ax, ay), (bx, by), (cx, cy) = (
                vertices[i - 1],
                vertices[i],
                vertices[(i + 1) % len(vertices)],
            )
            cross = (bx - ax) * (cy - by) - (by - ay) * (cx - bx)
            if cross <= 0.0:
                turn = "is straight or repeats a vertex" if cross == 0.0 else "turns clockwise"
                raise ValueError(
                    f"Polygon.vertices must be convex and counter-clockwise; the boundary "
                    f"{turn} at vertex {i} {vertices[i]}"
                )
            total_turn += math.atan2(cross, (bx - ax) * (cx - bx) + (by - ay) * (cy - by))
        # Left turns everywhere can still wind around twice (a pentagram).
        if total_turn > 2.0 * math.pi + 1e-6:
            raise ValueError("Polygon.vertices wind around more than once (not a convex polygon)")


Shape = Circle | Box | Polygon
SHAPE_TYPES: tuple[type, ...] = (Circle, Box, Polygon)


# ---------------------------------------------------------------- motions
@dataclass(frozen=True)
class Bounce:
    """Constant ``velocity`` [m/s] (non-zero, at most :data:`MAX_OBSTACLE_SPEED` fast),
    reflecting off the edges of ``region``.

    ``region = (x_min, y_min, x_max, y_max)`` bounds the obstacle's whole body: the
    body's axis-aligned bounding box never leaves it.
    """

    velocity: Vec2
    region: Region

    def __post_init__(self) -> None:
        velocity = _vector("Bounce", "velocity", self.velocity, 2)
        if velocity == (0.0, 0.0):
            raise ValueError("Bounce.velocity must be non-zero (use motion=None for a static one)")
        _speed("Bounce", "velocity", math.hypot(*velocity))
        _set(self, "velocity", velocity)
        _set(self, "region", _region("Bounce", "region", self.region))

    @property
    def speed(self) -> float:
        return math.hypot(*self.velocity)


@dataclass(frozen=True)
class Waypoints:
    """Back and forth along the polyline ``position -> points[0] -> ... -> points[-1]``.

    The centre moves at ``speed`` [m/s] (in ``(0, 5]``) and reverses at both ends; ``points`` has
    at least one entry and the polyline has non-zero length.
    """

    points: tuple[Vec2, ...]
    speed: float

    def __post_init__(self) -> None:
        _set(self, "points", _points("Waypoints", "points", self.points, 1))
        _set(
            self, "speed", _speed("Waypoints", "speed", _positive("Waypoints", "speed", self.speed))
        )


@dataclass(frozen=True)
class Orbit:
    """Circular orbit of the centre about ``center`` at ``angular_speed`` [rad/s] (non-zero;
    negative is clockwise).

    The radius is the distance from ``center`` to the obstacle's initial position (> 0);
    the linear speed ``|angular_speed| * radius`` must be at most :data:`MAX_OBSTACLE_SPEED`;
    the body keeps its orientation (it translates, it does not spin).
    """

    center: Vec2
    angular_speed: float

    def __post_init__(self) -> None:
        _set(self, "center", _vector("Orbit", "center", self.center, 2))
        angular_speed = _real("Orbit", "angular_speed", self.angular_speed)
        if angular_speed == 0.0:
            raise ValueError("Orbit.angular_speed must be non-zero")
        _set(self, "angular_speed", angular_speed)


@dataclass(frozen=True)
class RandomWalk:
    """Bounded random walk: constant ``speed`` [m/s] (in ``(0, 5]``), heading diffusing with
    ``heading_noise`` [rad/sqrt(s)] (>= 0), reflecting off the edges of ``region`` (which
    bounds the whole body, as for :class:`Bounce`). Its randomness comes from the env's seed.
    """

    speed: float
    region: Region
    heading_noise: float = 1.0

    def __post_init__(self) -> None:
        _set(
            self,
            "speed",
            _speed("RandomWalk", "speed", _positive("RandomWalk", "speed", self.speed)),
        )
        _set(self, "region", _region("RandomWalk", "region", self.region))
        noise = _real("RandomWalk", "heading_noise", self.heading_noise)
        if noise < 0.0:
            raise ValueError(f"RandomWalk.heading_noise must be >= 0, got {noise}")
        _set(self, "heading_noise", noise)


Motion = Bounce | Waypoints | Orbit | RandomWalk
MOTION_TYPES: tuple[type, ...] = (Bounce, Waypoints, Orbit, RandomWalk)


@dataclass(frozen=True)
class Obstacle:
    """An obstacle: ``shape`` placed at ``position`` [m] with orientation ``angle`` [rad].

    ``motion=None`` makes it static; otherwise it is a kinematic body following the
    motion from this initial pose. The body must fit its motion: inside a Bounce or
    RandomWalk ``region`` (and smaller than it), a Waypoints polyline of non-zero length,
    an Orbit of non-zero radius.
    """

    shape: Shape
    position: Vec2
    angle: float = 0.0
    motion: Motion | None = None
    name: str = ""

    def __post_init__(self) -> None:
        owner = f"Obstacle {self.name!r}" if self.name else "Obstacle"
        check_instance(owner, "shape", self.shape, SHAPE_TYPES)
        check_instance(owner, "motion", self.motion, MOTION_TYPES, allow_none=True)
        check_str(owner, "name", self.name)
        _set(self, "position", check_reals(owner, "position", self.position, 2))
        _set(self, "angle", check_real(owner, "angle", self.angle))
        _check_motion_fits(owner, self)

    @property
    def is_moving(self) -> bool:
        return self.motion is not None

    @property
    def speed(self) -> float:
        """Linear speed of the centre [m/s] (0 for a static obstacle)."""
        motion = self.motion
        if motion is None:
            return 0.0
        if isinstance(motion, Orbit):
            return abs(motion.angular_speed) * math.dist(motion.center, self.position)
        return motion.speed

    def label(self, index: int) -> str:
        """``"obstacles[3] (name 'crate')"``: how error messages name this entry."""
        return f"obstacles[{index}] (name {self.name!r})" if self.name else f"obstacles[{index}]"


def body_half_extents(shape: Shape, angle: float) -> Vec2:
    """Half width and half height [m] of the axis-aligned box around ``shape`` rotated by
    ``angle`` [rad] (a bounding box, exact for every shape type)."""
    if isinstance(shape, Circle):
        return (shape.radius, shape.radius)
    if isinstance(shape, Box):
        hw, hh = 0.5 * shape.width, 0.5 * shape.height
        c, s = abs(math.cos(angle)), abs(math.sin(angle))
        return (hw * c + hh * s, hw * s + hh * c)
    c, s = math.cos(angle), math.sin(angle)
    xs = [x * c - y * s for x, y in shape.vertices]
    ys = [x * s + y * c for x, y in shape.vertices]
    # The polygon origin need not be its centre: a symmetric bound about the origin.
    return (max(abs(min(xs)), abs(max(xs))), max(abs(min(ys)), abs(max(ys))))


def _check_motion_fits(owner: str, obstacle: Obstacle) -> None:
    motion = obstacle.motion
    x, y = obstacle.position
    if isinstance(motion, (Bounce, RandomWalk)):
        hx, hy = body_half_extents(obstacle.shape, obstacle.angle)
        rx0, ry0, rx1, ry1 = motion.region
        kind = type(motion).__name__
        if 2.0 * hx >= rx1 - rx0 or 2.0 * hy >= ry1 - ry0:
            raise ValueError(
                f"{owner}: body ({2 * hx:.3g} m x {2 * hy:.3g} m) does not fit its {kind} "
                f"region {motion.region} with room to move"
            )
        if x - hx < rx0 or x + hx > rx1 or y - hy < ry0 or y + hy > ry1:
            raise ValueError(
                f"{owner}: body at {obstacle.position} is not inside its {kind} region "
                f"{motion.region}"
            )
    elif isinstance(motion, Waypoints):
        path = (obstacle.position, *motion.points)
        if all(p == path[0] for p in path):
            raise ValueError(f"{owner}: Waypoints path has zero length (all points equal)")
    elif isinstance(motion, Orbit):
        radius = math.dist(motion.center, obstacle.position)
        if radius == 0.0:
            raise ValueError(f"{owner}: Orbit radius is zero (position equals center)")
        _speed(owner, "motion speed (|angular_speed| * radius)", abs(motion.angular_speed) * radius)


@dataclass(frozen=True)
class Scenario:
    """A navigation task: the robot starts at ``start = (x, y, theta)`` and must visit
    ``goals`` in order (at least one).

    Args:
        arena: the walled rectangle.
        obstacles: static and moving obstacles; none may overlap another (moving ones
            count with their swept area) and all must lie inside the arena.
        start: robot start pose ``(x [m], y [m], theta [rad])``.
        goals: goal positions [m], visited in order.
        name: layout name or a free label.
        description: free text (ignored by ``==``).
        robot_radius: radius of the robot footprint [m] used for the clearance checks.
        clearance_margin: extra free space [m] required around the start and every goal,
            beyond ``robot_radius``, from walls, obstacles and swept areas.
    """

    arena: Arena
    obstacles: tuple[Obstacle, ...]
    start: tuple[float, float, float]
    goals: tuple[Vec2, ...]
    name: str = ""
    description: str = field(default="", compare=False)
    robot_radius: float = 0.105
    clearance_margin: float = 0.05

    def __post_init__(self) -> None:
        check_instance("Scenario", "arena", self.arena, Arena)
        obstacles = check_sequence("Scenario", "obstacles", self.obstacles)
        for i, obstacle in enumerate(obstacles):
            check_instance("Scenario", f"obstacles[{i}]", obstacle, Obstacle)
        _set(self, "obstacles", obstacles)
        _set(self, "start", check_reals("Scenario", "start", self.start, 3))
        _set(self, "goals", _point_tuple("Scenario", "goals", self.goals, 1))
        radius = check_real("Scenario", "robot_radius", self.robot_radius, **POSITIVE)
        _set(self, "robot_radius", radius)
        margin = check_real("Scenario", "clearance_margin", self.clearance_margin, low=0.0)
        _set(self, "clearance_margin", margin)
        # Imported here: the checks use pymunk (through geometry, which imports these
        # types), and building a value type alone should not need it.
        from zcbf_gym.envs.scenario_checks import check_scenario_geometry

        check_scenario_geometry(self)

    @property
    def clearance(self) -> float:
        """Free radius [m] required around the start and every goal."""
        return self.robot_radius + self.clearance_margin

    @property
    def static_obstacles(self) -> tuple[Obstacle, ...]:
        return tuple(o for o in self.obstacles if o.motion is None)

    @property
    def moving_obstacles(self) -> tuple[Obstacle, ...]:
        return tuple(o for o in self.obstacles if o.motion is not None)
