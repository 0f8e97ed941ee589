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

from dataclasses import dataclass, field

from zcbf_gym.envs.motion_base import MAX_OBSTACLE_SPEED, Motion
from zcbf_gym.envs.motion_registry import is_registered, motion_names
from zcbf_gym.envs.path_motions import Orbit, Waypoints
from zcbf_gym.envs.region_motions import Bounce, RandomWalk
from zcbf_gym.envs.shapes import (
    SHAPE_TYPES,
    Box,
    Circle,
    Polygon,
    Region,
    Shape,
    Vec2,
    _points,
    _positive,
    _real,
    _set,
    _vector,
    body_half_extents,
)

__all__ = [
    "MAX_OBSTACLE_SPEED",
    "SHAPE_TYPES",
    "Arena",
    "Bounce",
    "Box",
    "Circle",
    "Motion",
    "Obstacle",
    "Orbit",
    "Polygon",
    "RandomWalk",
    "Region",
    "Scenario",
    "Shape",
    "Vec2",
    "Waypoints",
    "body_half_extents",
]


@dataclass(frozen=True)
class Arena:
    """Axis-aligned rectangular arena enclosed by walls (the walls lie on its edges) [m]."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float

    def __post_init__(self) -> None:
        _set(self, "x_min", _real("Arena", "x_min", self.x_min))
        _set(self, "y_min", _real("Arena", "y_min", self.y_min))
        _set(self, "x_max", _real("Arena", "x_max", self.x_max))
        _set(self, "y_max", _real("Arena", "y_max", self.y_max))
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


@dataclass(frozen=True)
class Obstacle:
    """An obstacle: ``shape`` placed at ``position`` [m] with orientation ``angle`` [rad].

    ``motion=None`` makes it static; otherwise it is a kinematic body following the
    motion from this initial pose; ``motion`` is an instance of a registered kind
    (:mod:`zcbf_gym.envs.motion_registry`). The body must fit its motion
    (:meth:`~zcbf_gym.envs.motion_base.Motion.check_fits`): inside a Bounce or RandomWalk
    ``region`` (and smaller than it), a Waypoints polyline of non-zero length, an Orbit of
    non-zero radius.
    """

    shape: Shape
    position: Vec2
    angle: float = 0.0
    motion: Motion | None = None
    name: str = ""

    def __post_init__(self) -> None:
        owner = f"Obstacle {self.name!r}" if self.name else "Obstacle"
        if not isinstance(self.shape, SHAPE_TYPES):
            raise TypeError(f"{owner}.shape must be a Circle, Box or Polygon, got {self.shape!r}")
        if self.motion is not None and not is_registered(self.motion):
            raise TypeError(
                f"{owner}.motion must be None or a registered motion "
                f"({', '.join(motion_names())}; see zcbf_gym.envs.motion_registry), "
                f"got {self.motion!r}"
            )
        if not isinstance(self.name, str):
            raise TypeError(f"{owner}.name must be a str, got {self.name!r}")
        _set(self, "position", _vector(owner, "position", self.position, 2))
        _set(self, "angle", _real(owner, "angle", self.angle))
        if self.motion is not None:
            self.motion.check_fits(owner, self)

    @property
    def is_moving(self) -> bool:
        return self.motion is not None

    @property
    def speed(self) -> float:
        """Linear speed of the centre [m/s] (0 for a static obstacle)."""
        return 0.0 if self.motion is None else self.motion.centre_speed(self)

    def label(self, index: int) -> str:
        """``"obstacles[3] (name 'crate')"``: how error messages name this entry."""
        return f"obstacles[{index}] (name {self.name!r})" if self.name else f"obstacles[{index}]"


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
        if not isinstance(self.arena, Arena):
            raise TypeError(f"Scenario.arena must be an Arena, got {self.arena!r}")
        obstacles = tuple(self.obstacles)
        for i, obstacle in enumerate(obstacles):
            if not isinstance(obstacle, Obstacle):
                raise TypeError(f"Scenario.obstacles[{i}] must be an Obstacle, got {obstacle!r}")
        _set(self, "obstacles", obstacles)
        _set(self, "start", _vector("Scenario", "start", self.start, 3))
        _set(self, "goals", _points("Scenario", "goals", self.goals, 1))
        _set(self, "robot_radius", _positive("Scenario", "robot_radius", self.robot_radius))
        margin = _real("Scenario", "clearance_margin", self.clearance_margin)
        if margin < 0.0:
            raise ValueError(f"Scenario.clearance_margin must be >= 0, got {margin}")
        _set(self, "clearance_margin", margin)
        # Imported here, not at the top: the checks use pymunk, and importing the value
        # types alone should not load it. (No import cycle: the checks and the geometry
        # below them import no scenario module at run time.)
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
