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

from zcbf_gym.common.validation import (
    POSITIVE,
    check_instance,
    check_points,
    check_real,
    check_reals,
    check_sequence,
    check_str,
)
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
    _set,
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
        check_instance(owner, "shape", self.shape, SHAPE_TYPES)
        if self.motion is not None and not is_registered(self.motion):
            raise TypeError(
                f"{owner}.motion must be None or a registered motion "
                f"({', '.join(motion_names())}; see zcbf_gym.envs.motion_registry), "
                f"got {self.motion!r}"
            )
        check_str(owner, "name", self.name)
        _set(self, "position", check_reals(owner, "position", self.position, 2))
        _set(self, "angle", check_real(owner, "angle", self.angle))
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
        check_instance("Scenario", "arena", self.arena, Arena)
        obstacles = check_sequence("Scenario", "obstacles", self.obstacles)
        for i, obstacle in enumerate(obstacles):
            check_instance("Scenario", f"obstacles[{i}]", obstacle, Obstacle)
        _set(self, "obstacles", obstacles)
        _set(self, "start", check_reals("Scenario", "start", self.start, 3))
        _set(self, "goals", check_points("Scenario", "goals", self.goals, 1))
        radius = check_real("Scenario", "robot_radius", self.robot_radius, **POSITIVE)
        _set(self, "robot_radius", radius)
        margin = check_real("Scenario", "clearance_margin", self.clearance_margin, low=0.0)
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
