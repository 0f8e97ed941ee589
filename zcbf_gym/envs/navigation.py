"""The LiDAR navigation environment, registered as ``zcbf_gym/Navigation-v0``."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, SupportsFloat

import gymnasium as gym
import numpy as np

from zcbf_gym.common import LaserScan, ObservationLayout, RobotSpec
from zcbf_gym.common.actions import validate_action
from zcbf_gym.common.validation import check_choice, check_int, check_known_keys
from zcbf_gym.envs.env_config import (
    RewardConfig,
    dataclass_arg,
    generator_settings_arg,
    positive_arg,
    robot_arg,
)
from zcbf_gym.envs.generator import GeneratorConfig, resolve_scenario
from zcbf_gym.envs.lidar import LidarConfig, make_lidar
from zcbf_gym.envs.lidar_kernels import encode_scan
from zcbf_gym.envs.odometry import Odometry, OdometryConfig
from zcbf_gym.envs.rendering import (
    OverlayItem,
    Renderer,
    RenderFrame,
    goal_caption,
    validate_overlay_items,
)
from zcbf_gym.envs.scenario import Scenario
from zcbf_gym.envs.sensor_presets import lidar_arg, odometry_arg
from zcbf_gym.envs.world import World

ScenarioSpec = str | os.PathLike | Scenario | GeneratorConfig


class NavigationEnv(gym.Env[np.ndarray, np.ndarray]):
    """A unicycle robot with a 2-D LiDAR must visit goals in order among unknown obstacles.

    ## Description

    A TurtleBot3-like differential-drive robot (a disc, exact unicycle kinematics) drives
    in a walled rectangular arena with static and moving obstacles (circles, boxes, convex
    polygons), simulated with pymunk. It perceives the world only through a planar LiDAR
    (ray casts, optional noise and dropouts) and its own odometry; it must reach the goals
    of the scenario one after the other without touching anything. Scenarios come from
    named layouts (``paper-static-1``, ``-5``, ``-10``, ``-20``, ``paper-dynamic``), from
    a seeded random generator (``"random"``), or from a :class:`Scenario` object or a
    YAML/JSON file.

    ## Observation Space

    ``Box(low, high, (num_beams + 4,), float32)`` with finite bounds, laid out by
    :class:`~zcbf_gym.common.ObservationLayout` (``env.unwrapped.observation_layout``
    decodes it):

    - ``obs[0 : num_beams]``: LiDAR range / ``range_max`` in [0, 1]; 1.0 where a beam has no
      valid return (nothing within ``range_max``, below ``range_min``, or a dropout).
    - ``obs[num_beams : num_beams + 2]``: the current goal ``(dx, dy)`` [m] in the robot
      frame (x forward, y left) divided by ``goal_range`` and clipped to [-1, 1].
    - ``obs[num_beams + 2 : num_beams + 4]``: the last executed input
      ``(v / v_max, w / w_max)`` in [-1, 1] (zero after reset).

    The raw :class:`~zcbf_gym.common.LaserScan` is ``env.unwrapped.scan`` (in the sensor
    frame) and the odometry pose ``(x, y, theta)`` is ``env.unwrapped.odometry_pose``
    (exact by default; with ``odometry=`` it drifts, and the goal field of the observation
    is then seen from it too, as a real robot sees its goal). :meth:`ground_truth` exposes
    obstacle states for evaluation only; a controller that uses it is not the paper's method.

    ## Action Space

    ``Box(-1, 1, (2,), float32)``, mapped linearly onto the robot's input box by
    :meth:`RobotSpec.action_to_input`: ``-1 -> (v_min, -w_max)``, ``+1 -> (v_max, w_max)``
    (``v`` [m/s] forward speed, ``w`` [rad/s] turn rate, counter-clockwise positive), then
    scaled into any extra half-plane limits of the robot. Entries outside [-1, 1] are
    clipped; a non-finite action or one of another shape raises :class:`ValueError`, and
    strings, booleans, complex numbers or object arrays raise :class:`TypeError`
    (:func:`~zcbf_gym.common.actions.validate_action`). The input is held for one
    ``control_period``.

    ## Reward

    ``progress_weight * (d_before - d_after) + goal_bonus * [goal reached]
    - collision_penalty * [collision] - time_cost`` with ``d`` the distance [m] to the
    current goal (see :class:`RewardConfig` for the defaults). ``info["cost"]`` is 1.0 on
    a collision step and 0.0 otherwise, for constrained RL as in safety-gymnasium.

    ## Starting State

    The scenario's start pose, with the robot at rest; obstacles at their initial poses.

    ## Episode End

    A goal is reached when the robot centre is within ``goal_tolerance`` of it; the next
    goal then becomes current. The episode terminates when the last goal is reached
    (``info["is_success"]``) or when the robot collides (a collision on the same step as a
    goal counts only as a collision). The env itself never truncates: ``gym.make`` adds a
    ``TimeLimit`` of 3000 steps (300 s at 0.1 s); construct the class directly for no limit.

    ## Info

    Fresh scalars every step (and from ``reset``): ``cost`` (float), ``collision`` (bool),
    ``goal_reached`` (bool, a goal was reached on this step), ``is_success`` (bool, all
    goals reached without a collision), ``goal_index`` (int, index of the current goal =
    number reached), ``min_clearance`` (float [m], true distance from the robot's disc to
    the nearest obstacle or wall; <= 0 in contact), ``time`` (float [s], simulated time).

    ## Arguments

    ```python
    gym.make("zcbf_gym/Navigation-v0", scenario="random", n_static=10, n_dynamic=4)
    ```

    - ``scenario``: layout name, ``"random"``, a :class:`GeneratorConfig` (random with
      those settings), a :class:`Scenario` or a path to a YAML/JSON file.
      ``reset(options={"scenario": ...})`` replaces it from that episode on. Random specs
      draw a new scenario on every reset from the env's seeded generator.
    - ``robot``: ``"turtlebot3_burger"`` (default), ``"turtlebot3_waffle"``,
      ``"fast_diff_drive"`` (1 m/s, 2 rad/s, radius 0.2 m) or a :class:`RobotSpec`.
    - ``lidar``: a :class:`LidarConfig`, a dict of its fields, or a preset name of
      :data:`~zcbf_gym.envs.sensor_presets.LIDAR_PRESETS` (``"lds-01"``,
      ``"hokuyo-urg-04lx"``, ``"hokuyo-utm-30lx"``; a dict with a ``"preset"`` key
      overrides some of its fields). Default: the ideal sensor, 360 beams, 0.12-3.5 m
      like the LDS-01, no noise. The real-sensor effects (range-dependent noise, mixed
      pixels, dropouts, scan skew ``time_increment``, a ``mount`` pose in the robot frame)
      are in :mod:`~zcbf_gym.envs.lidar_effects`. With a mount the scan is in the sensor
      frame: a filter must compose the same mount onto the odometry pose.
    - ``odometry``: an :class:`~zcbf_gym.envs.odometry.OdometryConfig`, a dict of its
      fields, or ``"exact"`` (the default) / ``"wheel"``: random-walk drift per metre and
      per radian travelled, seeded from the env's generator.
    - ``control_period``: time an action is held [s], in (0, 1]; default 0.1.
    - ``substeps``: physics steps per control period, int in [1, 100]; default 4. Contact
      is checked continuously whatever the value (samples at most a quarter robot radius
      of motion apart, :mod:`zcbf_gym.envs.contact_kernels`), so long periods and fast
      robots or obstacles cannot pass through walls.
    - ``goal_tolerance``: goal radius [m], in (0, 10]; default 0.1.
    - ``goal_range``: goal distance that maps to 1.0 in the observation [m], in (0, 1000];
      default 10.
    - ``reward``: a :class:`RewardConfig` or a dict of its fields.
    - ``render_mode``: ``None``, ``"rgb_array"`` or ``"human"`` (needs the ``render`` extra).
    - ``generator`` / any other keyword (``n_static``, ``n_dynamic``, ...): settings of the
      random scenario generator, used whenever the scenario is ``"random"``; unknown names
      raise :class:`ValueError`, and a :class:`UserWarning` names any given with another
      scenario (they would only apply after ``reset(options={"scenario": "random"})``).

    ## Version History

    - v0: initial version.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario: ScenarioSpec = "random",
        *,
        robot: str | RobotSpec = "turtlebot3_burger",
        lidar: LidarConfig | Mapping[str, Any] | str | None = None,
        odometry: OdometryConfig | Mapping[str, Any] | str | None = None,
        control_period: float = 0.1,
        substeps: int = 4,
        goal_tolerance: float = 0.1,
        goal_range: float = 10.0,
        reward: RewardConfig | Mapping[str, Any] | None = None,
        render_mode: str | None = None,
        generator: Mapping[str, Any] | None = None,
        **generator_settings: Any,
    ) -> None:
        super().__init__()
        if render_mode is not None:
            check_choice("NavigationEnv", "render_mode", render_mode, self.metadata["render_modes"])
        substeps = check_int("NavigationEnv", "substeps", substeps, low=1, high=100)
        self.render_mode = render_mode
        self._robot = robot_arg(robot)
        self._lidar_config: LidarConfig = lidar_arg(lidar)
        self._odometry_config: OdometryConfig = odometry_arg(odometry)
        self._reward: RewardConfig = dataclass_arg("reward", reward, RewardConfig)
        self._control_period = positive_arg("control_period", control_period, 1.0)
        self._substeps = substeps
        self._goal_tolerance = positive_arg("goal_tolerance", goal_tolerance, 10.0)
        self._generator_settings = generator_settings_arg(
            generator, generator_settings, self._robot.radius, scenario
        )
        self._layout = ObservationLayout(
            num_beams=int(self._lidar_config.num_beams),
            range_max=float(self._lidar_config.range_max),
            goal_range=positive_arg("goal_range", goal_range, 1000.0),
            v_max=self._robot.v_max,
            w_max=self._robot.w_max,
        )
        self.metadata = {**self.metadata, "render_fps": 1.0 / self._control_period}
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(
            self._layout.low(), self._layout.high(), dtype=np.float32
        )
        self._scenario: Scenario | None = None
        self._set_scenario_spec(scenario)
        self._overlays: dict[str, tuple[OverlayItem, ...]] = {}
        self._renderer: Renderer | None = None
        self._world: World | None = None

    # ------------------------------------------------------------ configuration
    def _set_scenario_spec(self, spec: ScenarioSpec) -> None:
        """Resolve a fixed scenario once; random specs are drawn on every reset."""
        if isinstance(spec, GeneratorConfig):
            random_spec: GeneratorConfig | None = spec
        elif isinstance(spec, str) and spec == "random":
            random_spec = GeneratorConfig(**self._generator_settings)
        else:
            random_spec = None
        # Resolve before assigning: a bad spec leaves the previous one in place.
        fixed = None if random_spec else resolve_scenario(spec)
        self._random_spec, self._fixed_scenario = random_spec, fixed

    # ------------------------------------------------------------ gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; ``options={"scenario": spec}`` switches the scenario."""
        super().reset(seed=seed)
        options = {} if options is None else options
        check_known_keys("NavigationEnv", "reset", options, ("scenario",), what="options")
        if "scenario" in options:
            self._set_scenario_spec(options["scenario"])
        scenario_rng, world_rng, lidar_rng = self.np_random.spawn(3)
        if self._random_spec is not None:
            scenario = resolve_scenario(self._random_spec, scenario_rng)
        else:
            scenario = self._fixed_scenario
        assert scenario is not None
        self._scenario = scenario
        self._world = World(
            scenario,
            self._robot,
            world_rng,
            control_period=self._control_period,
            substeps=self._substeps,
        )
        if self._world.in_collision():
            raise ValueError(
                f"NavigationEnv: the robot ({self._robot.name}, radius {self._robot.radius} m) "
                f"starts in collision in scenario {scenario.name!r}; the scenario was checked "
                f"for a robot radius of {scenario.robot_radius} m"
            )
        self._lidar = make_lidar(self._lidar_config, self._world)
        self._lidar_rng = lidar_rng
        self._sweeping = self._lidar_config.time_increment > 0.0
        self._odometry: Odometry | None = None
        if not self._odometry_config.exact:
            # A child of the LiDAR's generator: spawning leaves its stream (and the env's
            # children of later resets) as they were without odometry drift.
            odometry_rng = lidar_rng.spawn(1)[0]
            start = (*self._world.robot_pose[:2], self._world.robot_heading_unwrapped)
            self._odometry = Odometry(self._odometry_config, np.array(start), odometry_rng)
        goals = np.array(scenario.goals, dtype=np.float64).reshape(-1, 2)
        goals.flags.writeable = False
        self._goals = goals
        self._goal_index = 0
        self._collided = False
        self._last_input = np.zeros(2)
        self._scan = self._lidar.scan(lidar_rng)
        pose = self._world.robot_pose
        self._distance = self._goal_distance(pose)
        estimate = pose if self._odometry is None else self._odometry.pose
        self._overlays.clear()
        if self._renderer is not None:
            self._renderer.set_arena(scenario.arena)
        info = self._info(False, False, self._world.min_clearance())
        observation = self._observe(estimate)
        if self.render_mode == "human":
            self.render()
        return observation, info

    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        world = self._world
        if world is None:
            raise RuntimeError("NavigationEnv.step called before reset()")
        u = self._action_to_input(action)
        collision = world.step(u)
        self._last_input = u
        pose = world.robot_pose
        if self._sweeping:
            self._lidar.record_motion(u)
        self._scan = self._lidar.scan(self._lidar_rng)
        estimate = pose
        if self._odometry is not None:
            self._odometry.update(pose, world.robot_heading_unwrapped)
            estimate = self._odometry.pose
        distance = self._goal_distance(pose)
        reward = self._reward.progress_weight * (self._distance - distance) - self._reward.time_cost
        goal_reached = (
            not collision
            and self._goal_index < len(self._goals)
            and distance <= self._goal_tolerance
        )
        if goal_reached:
            reward += self._reward.goal_bonus
            self._goal_index += 1
            distance = self._goal_distance(pose)
        if collision:
            reward -= self._reward.collision_penalty
            self._collided = True
        self._distance = distance
        terminated = collision or self._goal_index >= len(self._goals)
        observation = self._observe(estimate)
        info = self._info(collision, goal_reached, world.min_clearance())
        if self.render_mode == "human":
            self.render()
        return observation, float(reward), bool(terminated), False, info

    def _action_to_input(self, action: Any) -> np.ndarray:
        """Validate the action and map it onto ``(v, w)`` (:meth:`RobotSpec.action_to_input`)."""
        return self._robot.action_to_input(validate_action(action, "NavigationEnv action"))

    def _goal_distance(self, pose: np.ndarray) -> float:
        gx, gy = self._goals[min(self._goal_index, len(self._goals) - 1)].tolist()
        x, y, _ = pose.tolist()
        return math.hypot(gx - x, gy - y)

    def _observe(self, pose: np.ndarray) -> np.ndarray:
        """:meth:`ObservationLayout.encode` of the current state, with the scan field from
        a kernel (the numpy version was a sixth of the step; a test checks both agree).
        ``pose``: the robot's pose estimate (odometry), from which it sees its goal."""
        gx, gy = self._goals[min(self._goal_index, len(self._goals) - 1)].tolist()
        x, y, theta = pose.tolist()
        dx, dy = gx - x, gy - y
        c, s = math.cos(theta), math.sin(theta)
        layout = self._layout
        observation = np.empty(layout.size, dtype=np.float32)
        encode_scan(self._scan.ranges, self._scan.range_min, layout.range_max, observation)
        goal_range = layout.goal_range
        v, w = self._last_input.tolist()
        observation[layout.num_beams :] = (
            min(1.0, max(-1.0, (c * dx + s * dy) / goal_range)),
            min(1.0, max(-1.0, (c * dy - s * dx) / goal_range)),
            min(1.0, max(-1.0, v / layout.v_max)),
            min(1.0, max(-1.0, w / layout.w_max)),
        )
        return observation

    def _info(self, collision: bool, goal_reached: bool, min_clearance: float) -> dict[str, Any]:
        assert self._world is not None
        return {
            "cost": 1.0 if collision else 0.0,
            "collision": bool(collision),
            "goal_reached": bool(goal_reached),
            "is_success": bool(self._goal_index >= len(self._goals) and not self._collided),
            "goal_index": int(self._goal_index),
            "min_clearance": float(min_clearance),
            "time": float(self._world.time),
        }

    # ------------------------------------------------------------ rendering
    def render(self) -> np.ndarray | None:
        """Draw the current state: an RGB array (``rgb_array``) or a window (``human``)."""
        if self.render_mode is None:
            gym.logger.warn(
                "NavigationEnv.render() called without a render_mode; pass "
                "render_mode='rgb_array' or 'human' to the constructor."
            )
            return None
        world = self._require_world("render")
        if self._renderer is None:
            assert self._scenario is not None
            self._renderer = Renderer(
                self._scenario.arena, mode=self.render_mode, fps=self.metadata["render_fps"]
            )
        pose = world.robot_pose
        frame = RenderFrame(
            obstacle_outlines=world.obstacle_outlines(),
            obstacle_moving=[obstacle.is_moving for obstacle in world.obstacles],
            robot_pose=pose,
            robot_radius=self._robot.radius,
            scan_points=self._scan.to_points(self._lidar_pose()),
            goals=self._goals,
            goal_index=self._goal_index,
            overlays=dict(self._overlays),
            caption=f"t = {world.time:6.1f} s   {goal_caption(self._goal_index, len(self._goals))}",
        )
        return self._renderer.render(frame)

    def set_render_overlay(self, key: str, items: Sequence[OverlayItem]) -> None:
        """Draw ``items`` (world coordinates) on top of every frame until replaced.

        Each ``key`` holds one batch (a later call with the same key replaces it), so
        several owners can draw independently. ``reset()`` clears all overlays.
        """
        self._overlays[key] = validate_overlay_items(key, items)

    def clear_render_overlays(self, key: str | None = None) -> None:
        """Remove the overlay batch ``key``, or all batches when ``key`` is ``None``."""
        if key is None:
            self._overlays.clear()
        else:
            self._overlays.pop(key, None)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()

    # ------------------------------------------------------------ read-only state
    def _require_world(self, what: str) -> World:
        if self._world is None:
            raise RuntimeError(f"NavigationEnv.{what} is available after reset()")
        return self._world

    @property
    def scan(self) -> LaserScan:
        """The latest LiDAR scan (a frozen value, safe to keep)."""
        self._require_world("scan")
        return self._scan

    @property
    def scan_stamp(self) -> float:
        """Simulated time [s] of the latest scan's first beam, its ROS header stamp: the
        last beam is taken now, beam ``i`` at ``scan_stamp + i * scan.time_increment``."""
        world = self._require_world("scan_stamp")
        return float(world.time) - (self._scan.num_beams - 1) * self._scan.time_increment

    def _lidar_pose(self) -> np.ndarray:
        """Where the scan is drawn from: the sensor's pose now (the mount composed)."""
        return self._lidar.sensor_pose()

    @property
    def odometry_pose(self) -> np.ndarray:
        """Robot pose ``(x [m], y [m], theta [rad])`` from odometry, a fresh array: the
        true pose with exact odometry (the default), else the drifting estimate of
        :class:`~zcbf_gym.envs.odometry.Odometry`."""
        world = self._require_world("odometry_pose")
        return world.robot_pose if self._odometry is None else self._odometry.pose

    @property
    def odometry_config(self) -> OdometryConfig:
        return self._odometry_config

    @property
    def robot(self) -> RobotSpec:
        return self._robot

    @property
    def control_period(self) -> float:
        """Time each action is held [s]."""
        return self._control_period

    @property
    def observation_layout(self) -> ObservationLayout:
        return self._layout

    @property
    def lidar_config(self) -> LidarConfig:
        return self._lidar_config

    @property
    def reward_config(self) -> RewardConfig:
        return self._reward

    @property
    def goal_tolerance(self) -> float:
        """Goal radius [m]."""
        return self._goal_tolerance

    @property
    def scenario(self) -> Scenario:
        """The scenario of the current episode."""
        self._require_world("scenario")
        assert self._scenario is not None
        return self._scenario

    @property
    def goals(self) -> np.ndarray:
        """Goal positions ``(n_goals, 2)`` [m], a fresh array."""
        self._require_world("goals")
        return self._goals.copy()

    @property
    def goal_index(self) -> int:
        """Index of the current goal, which is also the number reached so far."""
        self._require_world("goal_index")
        return self._goal_index

    @property
    def current_goal(self) -> np.ndarray:
        """The goal being pursued ``(x, y)`` [m] (the last one once all are reached)."""
        self._require_world("current_goal")
        return self._goals[min(self._goal_index, len(self._goals) - 1)].copy()

    @property
    def sim_time(self) -> float:
        """Simulated time since reset [s]."""
        return float(self._require_world("sim_time").time)

    def ground_truth(self) -> dict[str, Any]:
        """True robot and obstacle states, fresh arrays: FOR EVALUATION ONLY.

        The safety filter must work from the scan and odometry alone; use this to score
        it, never to feed it. Keys: ``robot_pose`` (3,), ``robot_input`` (2,) [m/s,
        rad/s], ``obstacle_positions`` (n, 2), ``obstacle_angles`` (n,),
        ``obstacle_velocities`` (n, 2), ``obstacle_is_moving`` (n,),
        ``obstacle_bounding_radii`` (n,), ``obstacle_outlines`` (a list of ``(k, 2)``
        polygons or ``(cx, cy, r)`` circles [m]), ``min_clearance`` [m], ``in_collision``,
        ``time`` [s].
        """
        world = self._require_world("ground_truth")
        truth: dict[str, Any] = {
            "robot_pose": world.robot_pose,
            "robot_input": self._last_input.copy(),
        }
        for name, value in world.obstacle_states().items():
            truth[f"obstacle_{name}"] = np.array(value, copy=True)
        truth["obstacle_outlines"] = world.obstacle_outlines()
        truth["min_clearance"] = float(world.min_clearance())
        truth["in_collision"] = bool(world.in_collision())
        truth["time"] = float(world.time)
        return truth
