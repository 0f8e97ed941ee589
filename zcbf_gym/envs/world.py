"""The physical world: walls, obstacles and a unicycle robot, with a pymunk mirror.

Nothing here is a dynamics solver: every body follows a closed-form path. The robot is
integrated exactly with :func:`zcbf_gym.common.unicycle_arc` per substep, the obstacles by
:class:`zcbf_gym.envs.motions.ObstacleMotions` (straight chords between substep instants).

Contact is detected continuously by :func:`zcbf_gym.envs.contact_kernels.first_contact`
(compiled, on the flat :class:`~zcbf_gym.envs.shape_tables.ShapeTables`): samples no more
than :data:`CONTACT_SPACING` robot radii of relative motion apart, so neither a fast
robot nor a fast obstacle can pass through a wall or a thin obstacle between two checks,
whatever ``control_period`` and ``substeps`` are. At the default speeds and substeps every
sample is a substep end, exactly the old check after every substep; the recorded
trajectories are unchanged bit for bit.

The pymunk space mirrors the state for queries (``PymunkLidar``, :meth:`World.in_collision`,
tests): its bodies are moved there lazily, when :attr:`World.space` or a body is read,
because moving six bodies every step cost more than the whole contact check.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk

from zcbf_gym.common import RobotSpec, unicycle_arc
from zcbf_gym.common.validation import POSITIVE, check_instance, check_int, check_real, check_reals
from zcbf_gym.envs.contact_kernels import first_contact, signed_clearance
from zcbf_gym.envs.geometry import body_vertices, bounding_radius, obstacle_shapes
from zcbf_gym.envs.motions import ObstacleMotions
from zcbf_gym.envs.scenario import Circle, Obstacle, Scenario
from zcbf_gym.envs.shape_tables import ShapeTables

ROBOT_CATEGORY = 0b1
"""pymunk collision category of the robot shape (obstacles and walls keep all categories)."""

OBSTACLE_FILTER = pymunk.ShapeFilter(mask=pymunk.ShapeFilter.ALL_MASKS() ^ ROBOT_CATEGORY)
"""Query filter that sees every obstacle and wall but not the robot."""

CONTACT_SPACING = 0.25
"""Largest motion between two contact samples, as a fraction of the robot radius."""

_SET_POSITION = pymunk.Body.position.fset


class World:
    """Walls, static and moving obstacles and the robot, advanced one control period at a time.

    Args:
        scenario: the task (arena, obstacles, start pose); assumed validated.
        robot: robot description; its ``radius`` [m] sets the collision disc.
        rng: generator for the random-walk obstacles (the world's only randomness).
        control_period: duration of one :meth:`step` [s], > 0.
        substeps: physics substeps per control period, >= 1 (the grid of the obstacle
            paths; contact checks are added in between when things move fast).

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
        self._space = pymunk.Space()
        self.wall_shapes = self._add_walls()
        self._obstacle_bodies, self._obstacle_shapes = self._add_obstacles()
        self._motions = ObstacleMotions(self.obstacles, self.dt, rng)
        self._moving_bodies = [self._obstacle_bodies[i] for i in self._motions.order]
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
        self._robot_body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self._robot_body.position = (float(self._pose[0]), float(self._pose[1]))
        self._robot_body.angle = float(self._pose[2])
        self._robot_shape = pymunk.Circle(self._robot_body, float(robot.radius))
        self._robot_shape.filter = pymunk.ShapeFilter(categories=ROBOT_CATEGORY)
        self._space.add(self._robot_body, self._robot_shape)
        self._pymunk_stale = False
        self._setup_contact()
        self.time = 0.0
        self.collided = False

    # ------------------------------------------------------------ construction
    def _add_walls(self) -> list[pymunk.Segment]:
        a = self.scenario.arena
        corners = [(a.x_min, a.y_min), (a.x_max, a.y_min), (a.x_max, a.y_max), (a.x_min, a.y_max)]
        walls = [
            pymunk.Segment(self._space.static_body, corners[i], corners[(i + 1) % 4], 0.0)
            for i in range(4)
        ]
        self._space.add(*walls)
        return walls

    def _add_obstacles(self) -> tuple[list[pymunk.Body], list[list[pymunk.Shape]]]:
        bodies, shapes = [], []
        for obstacle in self.obstacles:
            kind = pymunk.Body.KINEMATIC if obstacle.is_moving else pymunk.Body.STATIC
            body = pymunk.Body(body_type=kind)
            made = obstacle_shapes(obstacle, body)
            self._space.add(body, *made)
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
        self._pose = np.array(check_reals("World.teleport_robot", "pose", pose, 3))
        self._pymunk_stale = True
        self._clearance = self._clearance_now()

    @property
    def substep_count(self) -> int:
        """Physics substeps simulated since construction."""
        return self._motions.substep

    def step(self, u: np.ndarray) -> bool:
        """Advance one control period with the input ``u = (v [m/s], w [rad/s])``.

        ``u`` is applied as given (the caller enforces the input set). Contact is checked
        continuously (:mod:`zcbf_gym.envs.contact_kernels`): between two checks neither
        the robot nor any obstacle moves more than :data:`CONTACT_SPACING` robot radii,
        so neither can pass through a wall or a thin obstacle. On the first contact the
        robot stops where it touched; the obstacles finish the substep in which it
        happened and :attr:`time` advances by the substeps begun. At the default speeds
        and substeps the checks fall on the substep ends, as before.

        Returns:
            True if the robot disc touched or overlapped an obstacle or wall.
        """
        v, w = float(u[0]), float(u[1])
        if not (math.isfinite(v) and math.isfinite(w)):
            raise ValueError(f"World.step input u = (v, w) must be finite, got {(v, w)}")
        dt, substeps = self.dt, self.substeps
        path = self._motions.advance_path(substeps, self.rng)
        x, y, theta = self._pose.tolist()
        rows = [(x, y, theta)]
        for _ in range(substeps):
            x, y, theta = unicycle_arc(x, y, theta, v, w, dt)
            rows.append((x, y, theta))
        poses = self._poses
        poses[...] = rows
        contact = first_contact(
            poses, v, w, dt, self._moving_rows, path, self._scratch_centres,
            *self._contact_args,
        )  # fmt: skip
        stop = self._contact_out
        collided = contact >= 0
        self._pose = stop[:3].copy() if collided else poses[substeps].copy()
        self._motions.commit(contact + 1 if collided else substeps)
        if self._motions.count:
            self._positions[self._motions.order] = self._motions.positions
            # For velocity_table, done only when asked (the path view lasts until the
            # next step): ~2 us a step that an ideal LiDAR never needs.
            self._last_path = path
            self._last_substep = contact + 1 if collided else substeps
        # On contact the obstacles moved on to the end of the substep.
        self._clearance = self._clearance_now() if collided else float(stop[3])
        self._pymunk_stale = True
        self.time = self._motions.substep * dt
        self.collided = collided
        return collided

    def in_collision(self) -> bool:
        """Whether the robot disc touches or overlaps any obstacle or wall (pymunk query,
        independent of the contact kernel)."""
        return bool(self.space.shape_query(self._robot_shape))

    def min_clearance(self) -> float:
        """Distance [m] from the robot disc to the nearest obstacle or wall.

        ``<= 0`` when touching or overlapping (minus the penetration of the centre-nearest
        shape), as pymunk's ``point_query_nearest`` on the robot centre minus the radius
        (computed by :func:`~zcbf_gym.envs.contact_kernels.signed_clearance`; a test
        compares the two).
        """
        return self._clearance

    # ------------------------------------------------------------ contact and pymunk
    def _setup_contact(self) -> None:
        self._moving_rows = np.ascontiguousarray(self._motions.order, dtype=np.intp)
        self._scratch_centres = self._centres.copy()  # static rows never change
        self._poses = np.empty((self.substeps + 1, 3))
        self._contact_out = np.empty(4)
        self._contact_args = (
            float(self.robot.radius),
            CONTACT_SPACING * float(self.robot.radius),
            *self._table_args,
            self._contact_out,
        )
        self._clearance = self._clearance_now()
        self._velocities = np.zeros_like(self._centres)
        self._substep_motion = np.empty((self._motions.count, 2))
        self._last_path: np.ndarray | None = None
        self._last_substep = 0
        if self._motions.count:
            self._velocities[self._motions.order] = self._motions.velocities()

    @property
    def _table_args(self) -> tuple[np.ndarray, ...]:
        t = self.shape_tables
        return (
            t.seg_start,
            t.seg_end,
            t.seg_normal,
            t.seg_owner,
            t.poly_bounds,
            t.circle_owner,
            t.circle_radius,
        )

    def _clearance_now(self) -> float:
        x, y = float(self._pose[0]), float(self._pose[1])
        distance = signed_clearance(x, y, self._centres, *self._table_args)
        return float(distance) - float(self.robot.radius)

    def _sync_pymunk(self) -> None:
        """Move the pymunk bodies to the world's state (done lazily: only queries and
        tests look at them, and setting a body costs ~1 us)."""
        if not self._pymunk_stale:
            return
        self._pymunk_stale = False
        space = self._space
        for body, position in zip(
            self._moving_bodies, self._motions.positions.tolist(), strict=True
        ):
            _SET_POSITION(body, position)
            space.reindex_shapes_for_body(body)
        x, y, theta = self._pose.tolist()
        _SET_POSITION(self._robot_body, (x, y))
        self._robot_body.angle = theta
        space.reindex_shapes_for_body(self._robot_body)

    @property
    def space(self) -> pymunk.Space:
        """The pymunk space, its bodies moved to the current state."""
        self._sync_pymunk()
        return self._space

    @property
    def robot_body(self) -> pymunk.Body:
        """The robot's kinematic body (at the current pose)."""
        self._sync_pymunk()
        return self._robot_body

    @property
    def robot_shape(self) -> pymunk.Circle:
        """The robot's collision disc (at the current pose)."""
        self._sync_pymunk()
        return self._robot_shape

    @property
    def obstacle_bodies(self) -> list[pymunk.Body]:
        """One pymunk body per obstacle (kinematic if moving), at the current state."""
        self._sync_pymunk()
        return self._obstacle_bodies

    @property
    def obstacle_shapes(self) -> list[list[pymunk.Shape]]:
        """The pymunk shapes of each obstacle, at the current state."""
        self._sync_pymunk()
        return self._obstacle_shapes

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

    def velocity_table(self) -> np.ndarray:
        """Centre velocities ``(n + 1, 2)`` [m/s] in :attr:`centre_table` rows (the last
        row, the walls' owner, and static obstacles zero): the average over the last
        substep (instantaneous before the first step), for the LiDAR's scan skew. A
        read-only view, updated in place; computed from the path the step already has
        (the analytic velocities cost ~40 us a step)."""
        if self._last_path is not None:
            path, done = self._last_path, self._last_substep
            moved = np.subtract(path[done], path[done - 1], out=self._substep_motion)
            self._velocities[self._motions.order] = moved / self.dt
            self._last_path = None
        view = self._velocities.view()
        view.flags.writeable = False
        return view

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
    check_instance("World", "scenario", scenario, Scenario)
    check_instance("World", "robot", robot, RobotSpec)
    check_instance("World", "rng", rng, np.random.Generator)
    check_real("World", "control_period", control_period, **POSITIVE)
    check_int("World", "substeps", substeps, low=1)
