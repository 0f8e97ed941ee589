"""Issue #13's targets: the perception on a fast robot with every sensor effect on.

A :class:`~zcbf_gym.envs.NavigationEnv` with the ``fast_diff_drive`` robot (1 m/s,
2 rad/s), wheel odometry (``odometry="wheel"``: the perception sees the drifting
``odometry_pose``, the world moves the true one) and a real LiDAR preset with scan skew
(``time_increment``), range-dependent noise, mixed pixels and dropouts. Each seeded
episode draws a walled arena with static obstacles and people-sized movers walking at
0.5-1.5 m/s (bounces and back-and-forth lines, :class:`~zcbf_gym.envs.GeneratorConfig`);
the robot wanders at up to 1 m/s with a scan-only nominal policy (:func:`wander`), and
the episode ends at its first collision or after ``duration``. :class:`LocalPerception`
runs on every scan with the odometry pose and the config a user would build for the
sensor (:func:`moving_config`).

Scoring: the perception's points (odometry frame) are moved into the true frame with the
known odometry error of this scan, each is owned by the nearest true outline (obstacles
or the four walls) and each cluster by the owner of most of its points. The figures:

- static: share of the track-frames of static obstacles and wall chunks that are static,
  once the track is 1 s old (target >= 99 %);
- latency: a *sighting* of a mover starts when it is seen after 1 s out of sight (or
  for the first time) and is judged when it is seen again >= 1 s later; it is a hit when
  a track on it is dynamic within 1 s of the start (target: >= 95 % of the sightings);
- velocity: RMS error of the dynamic tracks on movers (1 s old or more) against the true
  velocity seen in the odometry frame (target <= 0.1 m/s); frames within 1 s after a
  change of the true velocity (a bounce, a turn at a line's end) are reported apart,
  since no constant-acceleration filter follows a step.

``perception_report.py --moving`` prints them; ``tests/perception/test_moving_targets.py``
asserts them on a few seeds.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from zcbf_gym.envs import NavigationEnv
from zcbf_gym.envs.generator import GeneratorConfig
from zcbf_gym.envs.sensor_presets import LIDAR_PRESETS
from zcbf_gym.perception import LocalPerception, PerceptionConfig, PerceptionResult
from zcbf_gym.perception.config import RECORDED_POSE_ERROR
from zcbf_gym.perception.free_space import FreeSpaceConfig

WALLS = -1
"""Owner id of points on the arena walls (obstacles are 0..n-1)."""
MOVING_LIDARS = ("hokuyo-urg-04lx", "lds-01")
"""The presets the episodes alternate between (10 Hz and 5 Hz, both with skew)."""
CONFIGS = (("no deskew", {"deskew": False}), ("no free sp", {"free_space": None}), ("default", {}))
"""The configs :func:`report_moving` compares (overrides of :func:`moving_config`)."""
SIGHTING_GAP = 1.0
"""Time out of sight [s] after which seeing a mover again starts a new sighting."""


def scene_generator() -> GeneratorConfig:
    """A 12 m x 8 m room: 6 static obstacles, 4 people-sized movers at 0.5-1.5 m/s."""
    return GeneratorConfig(
        arena_size=(12.0, 8.0),
        n_static=6,
        n_dynamic=4,
        shape_mix=(0.6, 0.4, 0.0),
        size_range=(0.35, 0.6),
        min_gap=0.8,
        speed_range=(0.5, 1.5),
        motion_mix=(0.5, 0.5, 0.0, 0.0),
        motion_extent=(3.0, 6.0),
        n_goals=4,
        min_goal_distance=3.0,
        robot_radius=0.2,
    )


def moving_config(preset: str) -> PerceptionConfig:
    """The perception config a user would build for the LiDAR ``preset`` with odometry
    poses: :meth:`PerceptionConfig.for_scan_period` of its scan period, the pose-error
    terms of :data:`~zcbf_gym.perception.config.RECORDED_POSE_ERROR`, and the sensor's
    range noise (its datasheet values) in the free-space test."""
    sensor = LIDAR_PRESETS[preset]
    free_space = FreeSpaceConfig(
        range_noise_std=sensor.noise_std, range_noise_per_metre=sensor.noise_per_metre
    )
    return PerceptionConfig.for_scan_period(
        sensor.scan_time, free_space=free_space, **RECORDED_POSE_ERROR
    )


def wander(scan_ranges: np.ndarray, angles: np.ndarray, goal_bearing: float) -> np.ndarray:
    """A scan-only nominal policy: head for the goal at 1 m/s, slow down and turn towards
    the freer side when something is within 1.2 m ahead. ``(v [m/s], w [rad/s])``."""
    ranges = np.where(np.isfinite(scan_ranges), scan_ranges, 10.0)
    ranges = np.where(scan_ranges == -np.inf, 0.0, ranges)
    bearing = np.arctan2(np.sin(angles), np.cos(angles))
    ahead = np.abs(bearing) < 0.5
    nearest = float(ranges[ahead].min()) if ahead.any() else 10.0
    if nearest < 1.2:
        left = ranges[(bearing > 0.3) & (bearing < 1.6)]
        right = ranges[(bearing < -0.3) & (bearing > -1.6)]
        freer_left = (left.mean() if left.size else 0.0) >= (right.mean() if right.size else 0.0)
        side = 1.0 if freer_left else -1.0
        return np.array([max(0.0, nearest - 0.5), 2.0 * side])
    turn = float(np.clip(2.5 * goal_bearing, -2.0, 2.0))
    return np.array([1.0 * max(math.cos(goal_bearing), 0.0) ** 2, turn])


@dataclass
class MovingMetrics:
    """Figures of one or more episodes (see the module docstring)."""

    static_frames: int = 0
    static_correct: int = 0
    wall_frames: int = 0
    wall_correct: int = 0
    latencies: list[float] = field(default_factory=list)
    velocity_errors: list[float] = field(default_factory=list)
    reversal_errors: list[float] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    episodes: int = 0
    collisions: int = 0
    robot_speeds: list[float] = field(default_factory=list)

    def add(self, other: MovingMetrics) -> None:
        for name, value in vars(other).items():
            setattr(self, name, getattr(self, name) + value)

    @property
    def all_static_share(self) -> float:
        frames = self.static_frames + self.wall_frames
        return (self.static_correct + self.wall_correct) / max(frames, 1)

    @property
    def static_share(self) -> float:
        return self.static_correct / max(self.static_frames, 1)

    @property
    def wall_share(self) -> float:
        return self.wall_correct / max(self.wall_frames, 1)

    @property
    def detected_share(self) -> float:
        hits = sum(latency <= 1.0 + 1e-9 for latency in self.latencies)
        return hits / max(len(self.latencies), 1)

    @property
    def velocity_rms(self) -> float:
        errors = self.velocity_errors
        return float(np.sqrt(np.mean(np.square(errors)))) if errors else 0.0

    @property
    def reversal_rms(self) -> float:
        errors = self.reversal_errors
        return float(np.sqrt(np.mean(np.square(errors)))) if errors else 0.0


def owners(outlines: list[np.ndarray], arena: tuple, points: np.ndarray) -> np.ndarray:
    """The nearest true outline of each point (obstacle index, or :data:`WALLS`)."""
    x_min, y_min, x_max, y_max = arena
    walls = np.array([[x_min, y_min], [x_max, y_min], [x_max, y_max], [x_min, y_max]])
    distance = np.empty((points.shape[0], len(outlines) + 1))
    for column, outline in enumerate([*outlines, walls]):
        if outline.ndim == 1:
            distance[:, column] = np.abs(np.hypot(*(points - outline[:2]).T) - outline[2])
            continue
        start, edge = outline, np.roll(outline, -1, axis=0) - outline
        offset = points[:, None, :] - start[None]
        u = np.clip((offset * edge).sum(-1) / (edge * edge).sum(-1), 0.0, 1.0)
        gap = offset - u[..., None] * edge
        distance[:, column] = np.hypot(gap[..., 0], gap[..., 1]).min(axis=1)
    owner = np.argmin(distance, axis=1)
    owner[owner == len(outlines)] = WALLS
    return owner


def odometry_to_true(odometry: np.ndarray, true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(R, t)`` with ``R p + t`` the true-frame point of an odometry-frame point ``p``."""
    turn = true[2] - odometry[2]
    c, s = math.cos(turn), math.sin(turn)
    rotation = np.array([[c, -s], [s, c]])
    return rotation, true[:2] - rotation @ odometry[:2]


class _Score:
    """Per-episode bookkeeping of tracks and sightings."""

    def __init__(self, n: int, moving: np.ndarray) -> None:
        self.moving = moving
        self.track_start: dict[int, float] = {}
        self.last_seen = np.full(n, -np.inf)
        self.sighting = np.full(n, np.nan)  # start of the current sighting
        self.detected = np.full(n, np.nan)  # first dynamic frame of the sighting
        self.judged = np.zeros(n, dtype=bool)
        self.velocity_change = np.full(n, -np.inf)

    def close_sightings(self, obstacles: np.ndarray, metrics: MovingMetrics) -> None:
        for i in obstacles:
            if not np.isnan(self.sighting[i]) and self.judged[i]:
                latency = self.detected[i] - self.sighting[i]
                metrics.latencies.append(math.inf if np.isnan(latency) else float(latency))
            self.sighting[i] = np.nan

    def frame(
        self,
        result: PerceptionResult,
        owner: np.ndarray,
        t: float,
        velocity_odometry: np.ndarray,
        metrics: MovingMetrics,
    ) -> None:
        row_of = {int(i): r for r, i in enumerate(result.ids)}
        for label, track_id in enumerate(result.cluster_track_ids):
            if track_id < 0:
                continue
            obstacle = int(np.bincount(owner[result.labels == label] + 1).argmax()) - 1
            row = row_of[int(track_id)]
            dynamic = bool(result.is_dynamic[row])
            old = t - self.track_start.setdefault(int(track_id), t) >= 1.0 - 1e-9
            if obstacle == WALLS or not self.moving[obstacle]:
                if obstacle == WALLS:
                    metrics.wall_frames += int(old)
                    metrics.wall_correct += int(old and not dynamic)
                else:
                    metrics.static_frames += int(old)
                    metrics.static_correct += int(old and not dynamic)
                continue
            if t - self.last_seen[obstacle] > SIGHTING_GAP + 1e-9:
                self.close_sightings(np.array([obstacle]), metrics)
                self.sighting[obstacle] = t
                self.detected[obstacle] = np.nan
                self.judged[obstacle] = False
            self.last_seen[obstacle] = t
            since = t - self.sighting[obstacle]
            if dynamic and np.isnan(self.detected[obstacle]):
                self.detected[obstacle] = t
            self.judged[obstacle] |= since >= 1.0 - 1e-9
            if dynamic and old:
                error = float(np.hypot(*(result.velocities[row] - velocity_odometry[obstacle])))
                if t - self.velocity_change[obstacle] < 1.0:
                    metrics.reversal_errors.append(error)
                else:
                    metrics.velocity_errors.append(error)


def run_moving_episode(
    seed: int,
    lidar: str | None = None,
    duration: float = 20.0,
    config: PerceptionConfig | None = None,
    odometry: str = "wheel",
    record: list | None = None,
    **lidar_overrides: object,
) -> MovingMetrics:
    """One seeded episode (``lidar``: a preset name; by default the seed alternates
    :data:`MOVING_LIDARS`; ``lidar_overrides`` change its fields, e.g. to switch an
    effect off), scored as the module docstring says. ``record`` (a list) gets every
    ``(scan, odometry pose, time)`` the perception was given."""
    preset = lidar or MOVING_LIDARS[seed % len(MOVING_LIDARS)]
    sensor = dataclasses.replace(LIDAR_PRESETS[preset], **lidar_overrides)
    period = sensor.scan_time
    env = NavigationEnv(
        scene_generator(),
        robot="fast_diff_drive",
        lidar=sensor,
        odometry=odometry,
        control_period=period,
    )
    env.reset(seed=seed)
    perception = LocalPerception(config or moving_config(preset))
    truth = env.ground_truth()
    n = truth["obstacle_positions"].shape[0]
    score = _Score(n, truth["obstacle_is_moving"])
    previous_velocity = truth["obstacle_velocities"]
    metrics = MovingMetrics(episodes=1)
    angles = sensor.angles
    arena = env.scenario.arena.bounds
    goals, target = env.goals, 0
    for _ in range(round(duration / period)):
        pose = env.odometry_pose
        if math.dist(pose[:2], goals[target]) < 0.5:
            target = (target + 1) % len(goals)  # round and round: the env's last goal
        goal = goals[target]  # would end the episode
        heading = math.atan2(goal[1] - pose[1], goal[0] - pose[0])
        bearing = math.remainder(heading - pose[2], math.tau)
        u = wander(env.scan.ranges, angles, bearing)
        action = env.robot.input_to_action(u)
        _, _, _, _, info = env.step(action)
        if info["collision"]:
            metrics.collisions += 1
            break
        truth = env.ground_truth()
        t = info["time"]
        metrics.robot_speeds.append(float(abs(truth["robot_input"][0])))
        velocity = truth["obstacle_velocities"]
        changed = np.hypot(*(velocity - previous_velocity).T) > 0.05
        score.velocity_change[changed] = t
        previous_velocity = velocity
        odometry = env.odometry_pose
        result = perception.update(env.scan, odometry, t)
        if record is not None:
            record.append((env.scan, odometry, t))
        metrics.times.append(result.diagnostics["time_total"])
        rotation, shift = odometry_to_true(odometry, truth["robot_pose"])
        if result.points.shape[0]:
            true_points = result.points @ rotation.T + shift
            owner = owners(truth["obstacle_outlines"], arena, true_points)
            score.frame(result, owner, t, velocity @ rotation, metrics)
    score.close_sightings(np.arange(n), metrics)
    env.close()
    return metrics


def run_moving(seeds: range, lidar: str | None = None, **overrides: object) -> MovingMetrics:
    """All episodes of ``seeds`` (with the LiDAR preset ``lidar``; by default each seed's
    of :data:`MOVING_LIDARS`), summed; ``overrides`` change fields of each episode's
    :func:`moving_config` (e.g. ``deskew=False``)."""
    total = MovingMetrics()
    for seed in seeds:
        preset = lidar or MOVING_LIDARS[seed % len(MOVING_LIDARS)]
        config = dataclasses.replace(moving_config(preset), **overrides)
        total.add(run_moving_episode(seed, lidar=preset, config=config))
    return total


def report_moving(episodes: int) -> None:
    """Print the three figures of issue #13 over ``episodes`` seeds with each LiDAR preset
    of :data:`MOVING_LIDARS` and both together: without deskewing, without the free-space
    evidence (the registration alone, deskewed), and by default; the time per scan of the
    three, interleaved, beside the ``np.add`` yardstick of the same run."""
    from perception_recordings import _yardstick

    print(
        f"\n{'moving (#13)':>15} {'config':>9} {'episodes':>8} {'collided':>8} {'static %':>8} "
        f"{'walls %':>8} {'sightings':>9} {'in 1 s %':>8} {'v RMS':>6} {'v RMS rev':>9} "
        f"{'median [ms]':>11}"
    )
    for name, overrides in CONFIGS:
        total = MovingMetrics()
        for preset in MOVING_LIDARS:
            m = run_moving(range(episodes), preset, **overrides)
            total.add(m)
            _print_moving(preset, name, m)
        _print_moving("both", name, total)
    for preset in MOVING_LIDARS:
        times = interleaved_times(preset)
        each = ", ".join(
            f"{name} {1e3 * time:.3f} ms" for (name, _), time in zip(CONFIGS, times, strict=True)
        )
        print(f"{preset:>15} time per scan on the same scans (seed 1), interleaved: {each}")
    print(f"np.add on 8 floats: {1e6 * _yardstick():.3f} us (yardstick)")


def interleaved_times(lidar: str, seed: int = 1, rounds: int = 3) -> list[float]:
    """Median time [s] per scan of each of :data:`CONFIGS` on the scans of one episode,
    the configs alternating scan by scan (``rounds`` passes)."""
    scans: list = []
    run_moving_episode(seed, lidar=lidar, record=scans)
    base = moving_config(lidar)
    configs = [dataclasses.replace(base, **overrides) for _, overrides in CONFIGS]
    times: list[list[float]] = [[] for _ in configs]
    for _ in range(rounds):
        perceptions = [LocalPerception(config) for config in configs]
        for scan, pose, t in scans:
            for perception, out in zip(perceptions, times, strict=True):
                out.append(perception.update(scan, pose, t).diagnostics["time_total"])
    return [float(np.median(each)) for each in times]


def _print_moving(lidar: str, name: str, m: MovingMetrics) -> None:
    print(
        f"{lidar:>15} {name:>9} {m.episodes:8d} {m.collisions:8d} "
        f"{100 * m.static_share:8.2f} {100 * m.wall_share:8.2f} {len(m.latencies):9d} "
        f"{100 * m.detected_share:8.1f} {m.velocity_rms:6.3f} {m.reversal_rms:9.3f} "
        f"{1e3 * np.median(m.times):11.3f}"
    )
