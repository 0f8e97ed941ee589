"""The physical world: a pymunk space with walls, obstacles and a unicycle robot.

pymunk is used as the collision and query engine, not as a dynamics solver: every body
is static or kinematic and follows a closed-form path. Before each ``space.step`` a
kinematic body gets the velocity ``(p_next - p) / dt`` so pymunk's position integration
lands (to rounding) on the analytic pose; the robot is integrated exactly with
:func:`zcbf_gym.common.unicycle_arc` per substep, the obstacles by
:class:`zcbf_gym.envs.motions.ObstacleMotions`. Collision is pymunk's exact shape query of
the robot disc, checked after every substep.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk

from zcbf_gym.common import RobotSpec, unicycle_arc
from zcbf_gym.envs.geometry import body_vertices, bounding_radius, obstacle_shapes
from zcbf_gym.envs.motions import ObstacleMotions
from zcbf_gym.envs.scenario import Circle, Obstacle, Scenario
from zcbf_gym.envs.shape_tables import ShapeTables

ROBOT_CATEGORY = 0b1
"""pymunk collision category of the robot shape (obstacles and walls keep all categories)."""

OBSTACLE_FILTER = pymunk.ShapeFilter(mask=pymunk.ShapeFilter.ALL_MASKS() ^ ROBOT_CATEGORY)
"""Query filter that sees every obstacle and wall but not the robot."""

_SET_VELOCITY = pymunk.Body.velocity.fset
_SET_ANGULAR_VELOCITY = pymunk.Body.angular_velocity.fset


class World:
    """Walls, static and moving obstacles and the robot, advanced one control period at a time.

    Args:
        scenario: the task (arena, obstacles, start pose); assumed validated.
        robot: robot description; its ``radius`` [m] sets the collision disc.
        rng: generator for the random-walk obstacles (the world's only randomness).
        control_period: duration of one :meth:`step` [s], > 0.
        substeps: physics substeps per control period, >= 1; collisions are checked after
            each one.

    Attributes:
        space: the pymunk space (walls on its static body, one body per obstacle).
        robot_shape: the robot's collision disc.
        robot_body: the robot's kinematic body.
        obstacles: the scenario's obstacles, in the order of :meth:`obstacle_states` rows.
        obstacle_bodies: one pymunk body per obstacle (kinematic if moving).
        wall_shapes: the four wall segments.
        time: simulated time since construction [s].
        dt: physics substep ``control_period / substeps`` [s].
        collided: whether the last :meth:`step` ended in a collision.
    """

    def __init__(
        self,
        scenario: Scenario,
        robot: RobotSpec,
        rng: np.random.Generator,
        *,
        control_period: float = 0.1,
        substeps: int = 4,
    ) -> None:
        _check_arguments(scenario, robot, rng, control_period, substeps)
        self.scenario = scenario
        self.robot = robot
        self.rng = rng
        self.control_period = float(control_period)
        self.substeps = int(substeps)
        self.dt = self.control_period / self.substeps
        self.obstacles: tuple[Obstacle, ...] = tuple(scenario.obstacles)
        self.space = pymunk.Space()
        self.wall_shapes = self._add_walls()
        self.obstacle_bodies, self.obstacle_shapes = self._add_obstacles()
        self._motions = ObstacleMotions(self.obstacles, self.dt, rng)
        self._moving_bodies = [self.obstacle_bodies[i] for i in self._motions.order]
        # Obstacle centres and, in the last row, the origin (the walls' owner in the
        # shape tables); the kernels read the whole table, the rest of the world the view.
        self._centres = np.zeros((len(self.obstacles) + 1, 2))
        self._positions = self._centres[:-1]
        self._positions[...] = np.array([o.position for o in self.obstacles]).reshape(-1, 2)
        self.obstacle_positions = self._positions.view()
        """Current obstacle centres ``(n, 2)`` [m]: a read-only view, updated in place."""
        self.obstacle_positions.flags.writeable = False
        self.outline_offsets: tuple[np.ndarray | None, ...] = tuple(
            _rotated_vertices(o) for o in self.obstacles
        )
        """World-frame polygon vertices relative to the centre (constant: obstacles only
        translate), ``None`` for circles."""
        self.shape_tables = ShapeTables.build(
            scenario.arena,
            self.outline_offsets,
            tuple(getattr(o.shape, "radius", 0.0) for o in self.obstacles),
        )
        """The walls, edges and circles as flat arrays for the compiled kernels."""
        self._bounding_radii = np.array([bounding_radius(o.shape) for o in self.obstacles])
        self._bounding_radii = self._bounding_radii.reshape(len(self.obstacles))
        self._is_moving = np.array([o.is_moving for o in self.obstacles], dtype=bool)
        self._pose = np.array(scenario.start, dtype=np.float64)
        self.robot_body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.robot_body.position = (float(self._pose[0]), float(self._pose[1]))
        self.robot_body.angle = float(self._pose[2])
        self.robot_shape = pymunk.Circle(self.robot_body, float(robot.radius))
        self.robot_shape.filter = pymunk.ShapeFilter(categories=ROBOT_CATEGORY)
        self.space.add(self.robot_body, self.robot_shape)
        arena = scenario.arena
        self._query_distance = math.hypot(arena.x_max - arena.x_min, arena.y_max - arena.y_min)
        self.time = 0.0
        self.collided = False

    # ------------------------------------------------------------ construction
    def _add_walls(self) -> list[pymunk.Segment]:
        a = self.scenario.arena
        corners = [(a.x_min, a.y_min), (a.x_max, a.y_min), (a.x_max, a.y_max), (a.x_min, a.y_max)]
        walls = [
            pymunk.Segment(self.space.static_body, corners[i], corners[(i + 1) % 4], 0.0)
            for i in range(4)
        ]
        self.space.add(*walls)
        return walls

    def _add_obstacles(self) -> tuple[list[pymunk.Body], list[list[pymunk.Shape]]]:
        bodies, shapes = [], []
        for obstacle in self.obstacles:
            kind = pymunk.Body.KINEMATIC if obstacle.is_moving else pymunk.Body.STATIC
            body = pymunk.Body(body_type=kind)
            made = obstacle_shapes(obstacle, body)
            self.space.add(body, *made)
            bodies.append(body)
            shapes.append(made)
        return bodies, shapes

    # ------------------------------------------------------------ state
    @property
    def robot_pose(self) -> np.ndarray:
        """``(x [m], y [m], theta [rad])``, a fresh array; theta wrapped to ``[-pi, pi]``."""
        pose = self._pose.copy()
        pose[2] = math.remainder(pose[2], 2.0 * math.pi)
        return pose

    @property
    def centre_table(self) -> np.ndarray:
        """Obstacle centres ``(n + 1, 2)`` [m] and the origin (last row), for the
        kernels' :attr:`shape_tables` (read-only view, updated in place)."""
        view = self._centres.view()
        view.flags.writeable = False
        return view

    @property
    def robot_heading_unwrapped(self) -> float:
        """The integrated heading [rad] (not wrapped; equals the pymunk body angle)."""
        return float(self._pose[2])

    def teleport_robot(self, pose: np.ndarray | tuple[float, float, float]) -> None:
        """Place the robot at ``pose = (x [m], y [m], theta [rad])`` without moving time.

        For resets and tests; the pose may be anywhere (even in collision).
        """
        x, y, theta = (float(v) for v in pose)
        if not all(math.isfinite(v) for v in (x, y, theta)):
            raise ValueError(f"World.teleport_robot pose must be finite, got {(x, y, theta)}")
        self._pose = np.array([x, y, theta])
        self.robot_body.position = (x, y)
        self.robot_body.angle = theta
        self.space.reindex_shapes_for_body(self.robot_body)

    @property
    def substep_count(self) -> int:
        """Physics substeps simulated since construction."""
        return self._motions.substep

    def step(self, u: np.ndarray) -> bool:
        """Advance one control period with the input ``u = (v [m/s], w [rad/s])``.

        ``u`` is applied as given (the caller enforces the input set). Integration stops
        after the first substep that ends in a collision, leaving the robot and the
        obstacles there; :attr:`time` then advances by the substeps actually simulated.

        Returns:
            True if the robot disc touches or overlaps an obstacle or wall.
        """
        v, w = float(u[0]), float(u[1])
        if not (math.isfinite(v) and math.isfinite(w)):
            raise ValueError(f"World.step input u = (v, w) must be finite, got {(v, w)}")
        dt = self.dt
        velocities = self._motions.advance(self.substeps, self.rng)[1]
        robot_body, space, robot_shape = self.robot_body, self.space, self.robot_shape
        # The property setters called directly skip pymunk's Python __setattr__ hook
        # (0.37 vs 0.67 us per call; ~20 calls per step).
        set_velocity = _SET_VELOCITY
        x, y, theta = self._pose.tolist()
        done = 0
        collided = False
        for k in range(self.substeps):
            nx, ny, ntheta = unicycle_arc(x, y, theta, v, w, dt)
            set_velocity(robot_body, ((nx - x) / dt, (ny - y) / dt))
            _SET_ANGULAR_VELOCITY(robot_body, (ntheta - theta) / dt)
            for body, velocity in zip(self._moving_bodies, velocities[k], strict=True):
                set_velocity(body, velocity)
            space.step(dt)
            x, y, theta = nx, ny, ntheta
            done = k + 1
            if space.shape_query(robot_shape):
                collided = True
                break
        self._pose = np.array((x, y, theta))
        self._motions.commit(done)
        if self._motions.count:
            self._positions[self._motions.order] = self._motions.positions
        self.time = self._motions.substep * dt
        self.collided = collided
        return collided

    def in_collision(self) -> bool:
        """Whether the robot disc touches or overlaps any obstacle or wall (pymunk query)."""
        return bool(self.space.shape_query(self.robot_shape))

    def min_clearance(self) -> float:
        """Distance [m] from the robot disc to the nearest obstacle or wall.

        ``<= 0`` when touching or overlapping (minus the penetration of the centre-nearest
        shape). From pymunk's ``point_query_nearest`` on the robot centre, minus the radius.
        """
        hit = self.space.point_query_nearest(
            (float(self._pose[0]), float(self._pose[1])), self._query_distance, OBSTACLE_FILTER
        )
        if hit is None:
            return math.inf
        return float(hit.distance) - float(self.robot.radius)

    def obstacle_states(self) -> dict[str, np.ndarray]:
        """Ground truth per obstacle (rows in :attr:`obstacles` order), fresh arrays.

        Returns:
            ``positions`` (n, 2) [m], ``angles`` (n,) [rad], ``velocities`` (n, 2) [m/s]
            (instantaneous, analytic), ``is_moving`` (n,) bool, ``bounding_radii`` (n,) [m].
        """
        n = len(self.obstacles)
        velocities = np.zeros((n, 2))
        if self._motions.count:
            velocities[self._motions.order] = self._motions.velocities()
        return {
            "positions": self._positions.copy(),
            "angles": np.array([o.angle for o in self.obstacles], dtype=np.float64).reshape(n),
            "velocities": velocities,
            "is_moving": self._is_moving.copy(),
            "bounding_radii": self._bounding_radii.copy(),
        }

    def obstacle_outlines(self) -> list[np.ndarray]:
        """World-frame outlines for drawing, in :attr:`obstacles` order.

        Each entry is a ``(k, 2)`` polygon [m] (boxes and polygons, counter-clockwise) or a
        ``(3,)`` array ``(cx, cy, r)`` [m] for a circle.
        """
        outlines = []
        for obstacle, offsets, centre in zip(
            self.obstacles, self.outline_offsets, self._positions, strict=True
        ):
            if offsets is None:
                assert isinstance(obstacle.shape, Circle)
                outlines.append(np.array([centre[0], centre[1], obstacle.shape.radius]))
            else:
                outlines.append(offsets + centre)
        return outlines


def _rotated_vertices(obstacle: Obstacle) -> np.ndarray | None:
    vertices = body_vertices(obstacle.shape)
    if vertices is None:
        return None
    c, s = math.cos(obstacle.angle), math.sin(obstacle.angle)
    return vertices @ np.array([[c, s], [-s, c]])


def _check_arguments(
    scenario: object, robot: object, rng: object, control_period: float, substeps: int
) -> None:
    if not isinstance(scenario, Scenario):
        raise TypeError(f"World.scenario must be a Scenario, got {type(scenario).__name__}")
    if not isinstance(robot, RobotSpec):
        raise TypeError(f"World.robot must be a RobotSpec, got {type(robot).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"World.rng must be a numpy Generator, got {type(rng).__name__}")
    if isinstance(control_period, bool) or not isinstance(control_period, (int, float)):
        raise TypeError(f"World.control_period must be a number [s], got {control_period!r}")
    if not math.isfinite(control_period) or control_period <= 0.0:
        raise ValueError(f"World.control_period must be finite and > 0 [s], got {control_period}")
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)):
        raise TypeError(f"World.substeps must be an int >= 1, got {substeps!r}")
    if substeps < 1:
        raise ValueError(f"World.substeps must be >= 1, got {substeps}")
