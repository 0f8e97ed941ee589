"""The LiDAR navigation environment, registered as ``zcbf_gym/Navigation-v0``.

:class:`NavigationEnv` is the Gymnasium API and the order of events in an episode; what
it runs are modules of their own: the arguments and the scenario source
(:mod:`~zcbf_gym.envs.env_config`), the physics (:mod:`~zcbf_gym.envs.world`), the
sensors (:mod:`~zcbf_gym.envs.sensors`), the observation
(:mod:`~zcbf_gym.envs.observation_encoding`), the reward, the episode's end and the info
dict (:mod:`~zcbf_gym.envs.goal_progress`), the pictures (:mod:`~zcbf_gym.envs.scene_view`),
and the read-only views (:mod:`~zcbf_gym.envs.env_views`) with the evaluation-only truth
(:mod:`~zcbf_gym.envs.ground_truth`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, SupportsFloat

import gymnasium as gym
import numpy as np

from zcbf_gym.common import ObservationLayout, RobotSpec
from zcbf_gym.common.actions import validate_action
from zcbf_gym.common.validation import check_choice, check_int, check_known_keys
from zcbf_gym.envs.env_config import (
    RewardConfig,
    ScenarioSource,
    ScenarioSpec,
    dataclass_arg,
    generator_settings_arg,
    positive_arg,
    robot_arg,
)
from zcbf_gym.envs.env_views import NavigationViews
from zcbf_gym.envs.goal_progress import GoalProgress
from zcbf_gym.envs.lidar import LidarConfig
from zcbf_gym.envs.observation_encoding import encode_observation
from zcbf_gym.envs.odometry import OdometryConfig
from zcbf_gym.envs.rendering import OverlayItem
from zcbf_gym.envs.scene_view import SceneView
from zcbf_gym.envs.sensor_presets import lidar_arg, odometry_arg
from zcbf_gym.envs.sensors import EpisodeSensors
from zcbf_gym.envs.world import World

__all__ = ["NavigationEnv", "RewardConfig", "ScenarioSpec"]


class NavigationEnv(NavigationViews, gym.Env[np.ndarray, np.ndarray]):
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
        settings = generator_settings_arg(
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
        self._scenarios = ScenarioSource(scenario, settings)
        self._scene = SceneView(render_mode, self.metadata["render_fps"])
        self._world: World | None = None

    # ------------------------------------------------------------ gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; ``options={"scenario": spec}`` switches the scenario."""
        super().reset(seed=seed)
        options = {} if options is None else options
        check_known_keys("NavigationEnv", "reset", options, ("scenario",), what="options")
        if "scenario" in options:
            self._scenarios.set(options["scenario"])
        scenario_rng, world_rng, lidar_rng = self.np_random.spawn(3)
        self._scenario = scenario = self._scenarios.draw(scenario_rng)
        self._world = world = World(
            scenario,
            self._robot,
            world_rng,
            control_period=self._control_period,
            substeps=self._substeps,
        )
        if world.in_collision():
            raise ValueError(
                f"NavigationEnv: the robot ({self._robot.name}, radius {self._robot.radius} m) "
                f"starts in collision in scenario {scenario.name!r}; the scenario was checked "
                f"for a robot radius of {scenario.robot_radius} m"
            )
        self._sensors = EpisodeSensors(self._lidar_config, self._odometry_config, world, lidar_rng)
        self._progress = GoalProgress(
            scenario.goals, self._goal_tolerance, self._reward, world.robot_pose
        )
        self._last_input = np.zeros(2)
        self._scene.reset(scenario.arena)
        info = self._progress.info(False, False, world.min_clearance(), world.time)
        observation = self._observe(self._sensors.pose_estimate)
        if self.render_mode == "human":
            self.render()
        return observation, info

    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        world = self._world
        if world is None:
            raise RuntimeError("NavigationEnv.step called before reset()")
        u = self._robot.action_to_input(validate_action(action, "NavigationEnv action"))
        collision = world.step(u)
        self._last_input = u
        self._sensors.update(u)
        reward, goal_reached, terminated = self._progress.score(world.robot_pose, collision)
        observation = self._observe(self._sensors.pose_estimate)
        info = self._progress.info(collision, goal_reached, world.min_clearance(), world.time)
        if self.render_mode == "human":
            self.render()
        return observation, reward, terminated, False, info

    def _observe(self, pose: np.ndarray) -> np.ndarray:
        """The observation now, the goal seen from ``pose`` (the robot's pose estimate)."""
        scan, goal = self._sensors.scan, self._progress.current
        return encode_observation(self._layout, scan, goal, pose, self._last_input)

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
        scan_points = self._sensors.scan.to_points(self._sensors.sensor_pose())
        progress = self._progress
        return self._scene.draw(
            world, self._robot.radius, scan_points, progress.goals, progress.index
        )

    def set_render_overlay(self, key: str, items: Sequence[OverlayItem]) -> None:
        """Draw ``items`` (world coordinates) on top of every frame until replaced.

        Each ``key`` holds one batch (a later call with the same key replaces it), so
        several owners can draw independently. ``reset()`` clears all overlays.
        """
        self._scene.set_overlay(key, items)

    def clear_render_overlays(self, key: str | None = None) -> None:
        """Remove the overlay batch ``key``, or all batches when ``key`` is ``None``."""
        self._scene.clear_overlays(key)

    def close(self) -> None:
        self._scene.close()
        super().close()
