"""Accuracy of the local perception in the simulator, scored against its ground truth.

The robot drives a scripted, seeded waypoint path through a :class:`zcbf_gym.envs.World`
(pymunk arena with walls, static and moving obstacles) and scans it with the env's
:class:`~zcbf_gym.envs.lidar.Lidar` (range noise, dropouts); :class:`LocalPerception`
runs on every scan with the odometry pose. Each scan point is owned by the true outline
nearest to it (obstacles and the four walls; distances in numpy, cross-checked against
:func:`zcbf_gym.envs.geometry.point_clearance` by the tests); a cluster is owned by the
owner of most of its points. Figures (as ``perception_report.py`` prints them):

- static: share of track-frames of static obstacles classified static (t >= 1 s), with
  the wall chunks counted separately (ground truth static too) and both together;
- latency: first sight -> "dynamic" of each moving obstacle seen for >= 1 s (worst);
- velocity: RMS velocity error of moving obstacles' tracks after 1 s of tracking; frames
  within 1 s after a reversal of the true velocity (a bounce, a waypoint turn) are
  reported separately, since no constant-acceleration filter follows a step;
- coverage: share of clustered obstacle points within 3 noise sigma of their track's
  ellipse, and the share of obstacle points DBSCAN left as noise;
- flips: static -> dynamic changes of tracks on static obstacles and on walls (t >= 1 s).

Test and report share these functions (``tests/perception/test_accuracy_env.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from zcbf_gym.common.robot_spec import TURTLEBOT3_BURGER
from zcbf_gym.control.barriers import radial_barrier_values
from zcbf_gym.envs.layouts import get_layout
from zcbf_gym.envs.lidar import Lidar, LidarConfig
from zcbf_gym.envs.scenario import Arena, Bounce, Box, Circle, Obstacle, Orbit, Scenario, Waypoints
from zcbf_gym.envs.world import World
from zcbf_gym.perception import LocalPerception, PerceptionConfig, PerceptionResult

WALLS = -1
"""Owner id of points on the arena walls (obstacles are 0..n-1)."""


def _scene_static() -> tuple[Scenario, list[tuple[float, float]]]:
    obstacles = (
        Obstacle(Circle(0.3), (1.5, 0.8), name="pillar"),
        Obstacle(Box(0.5, 0.4), (2.8, -0.7), 0.4, name="crate"),
        Obstacle(Circle(0.2), (4.0, 0.9), name="post"),
        Obstacle(Box(0.8, 0.3), (0.2, -1.3), 0.0, name="bench"),
        Obstacle(Circle(0.25), (-0.5, 1.2), name="drum"),
        Obstacle(Box(0.3, 0.3), (4.6, -1.2), 0.7, name="box"),
    )
    scenario = Scenario(Arena(-1.5, -2.2, 5.5, 2.2), obstacles, (-0.8, 0.0, 0.0), ((5.0, 0.0),))
    path = [(1.0, -0.2), (2.2, 0.3), (3.6, 0.0), (4.8, 0.2), (4.2, 1.6), (2.5, 1.5), (0.5, 0.3)]
    return scenario, path


def _scene_dynamic() -> tuple[Scenario, list[tuple[float, float]]]:
    obstacles = (
        Obstacle(Circle(0.3), (1.2, 1.3), name="pillar"),
        Obstacle(Box(0.5, 0.4), (2.6, -2.0), 0.3, name="crate"),
        Obstacle(Circle(0.2), (5.0, 1.5), name="post"),
        Obstacle(Box(0.4, 0.6), (-0.6, -1.5), 0.0, name="locker"),
        Obstacle(
            Circle(0.2),
            (2.3, 1.0),
            motion=Bounce(velocity=(0.0, 0.25), region=(2.0, 0.6, 2.6, 2.4)),
            name="riser",
        ),
        Obstacle(
            Box(0.3, 0.3),
            (0.5, -1.0),
            motion=Bounce(velocity=(0.35, 0.0), region=(0.2, -1.4, 3.0, -0.6)),
            name="sweeper",
        ),
        Obstacle(
            Circle(0.2),
            (4.4, -0.8),
            motion=Orbit(center=(4.4, -1.4), angular_speed=0.5),
            name="orbiter",
        ),
        Obstacle(
            Circle(0.25),
            (5.9, -1.8),
            motion=Waypoints(points=((5.9, 1.8),), speed=0.3),
            name="shuttle",
        ),
    )
    scenario = Scenario(Arena(-1.5, -2.5, 7.0, 2.5), obstacles, (-0.8, 0.0, 0.0), ((5.0, 0.0),))
    path = [(1.0, 0.1), (3.0, 0.0), (4.8, 0.4), (4.0, 0.6), (1.5, 0.0)]
    return scenario, path


def _layout(
    name: str, path: list[tuple[float, float]]
) -> Callable[[], tuple[Scenario, list[tuple[float, float]]]]:
    return lambda: (get_layout(name), path)


SCENES = {
    "env-static": _scene_static,
    "env-dynamic": _scene_dynamic,
    "paper-static-5": _layout(
        "paper-static-5", [(1.0, -0.5), (2.6, -0.5), (4.4, -0.3), (6.0, 0.5), (4.4, -0.3)]
    ),
    "paper-static-10": _layout(
        "paper-static-10",
        [(1.0, 0.8), (2.8, 0.8), (4.6, 0.9), (4.6, 3.5), (4.3, 5.0), (2.0, 4.3), (0.0, 2.0)],
    ),
    "paper-static-20": _layout(
        "paper-static-20",
        [
            (0.8, 0.9),
            (2.3, 1.0),
            (3.6, 1.0),
            (5.2, 1.0),
            (5.2, 2.8),
            (3.7, 3.2),
            (2.2, 3.2),
            (2.3, 1.0),
        ],
    ),
    "paper-dynamic": _layout("paper-dynamic", [(0.7, -0.6), (2.3, -0.6), (2.3, 0.7), (0.7, 0.7)]),
}


def outline_distances(world: World, points: np.ndarray) -> np.ndarray:
    """Distance [m] from each point to each obstacle outline and to the walls, ``(m, n+1)``
    (the last column is the walls). Exact for circles, boxes and convex polygons."""
    outlines = world.obstacle_outlines()
    a = world.scenario.arena
    walls = np.array(
        [[a.x_min, a.y_min], [a.x_max, a.y_min], [a.x_max, a.y_max], [a.x_min, a.y_max]]
    )
    out = np.empty((points.shape[0], len(outlines) + 1))
    for column, outline in enumerate([*outlines, walls]):
        if outline.ndim == 1:
            out[:, column] = np.abs(np.hypot(*(points - outline[:2]).T) - outline[2])
            continue
        start, edge = outline, np.roll(outline, -1, axis=0) - outline
        offset = points[:, None, :] - start[None]
        u = np.clip((offset * edge).sum(-1) / (edge * edge).sum(-1), 0.0, 1.0)
        out[:, column] = np.hypot(*(offset - u[..., None] * edge).transpose(2, 0, 1)).min(axis=1)
    return out


@dataclass
class EnvMetrics:
    """Figures of one run (see the module docstring)."""

    static_frames: int = 0
    static_correct: int = 0
    static_flips: int = 0
    wall_flips: int = 0
    wall_frames: int = 0
    wall_correct: int = 0
    latencies: list[float] = field(default_factory=list)
    velocity_errors: list[float] = field(default_factory=list)
    reversal_errors: list[float] = field(default_factory=list)
    points: int = 0
    points_covered: int = 0
    noise_points: int = 0
    max_outside: float = 0.0
    moving_seen: int = 0
    latency_by_name: dict[str, float] = field(default_factory=dict)
    collided: bool = False
    times: list[float] = field(default_factory=list)

    @property
    def static_share(self) -> float:
        return self.static_correct / max(self.static_frames, 1)

    @property
    def wall_share(self) -> float:
        return self.wall_correct / max(self.wall_frames, 1)

    @property
    def all_static_share(self) -> float:
        frames = self.static_frames + self.wall_frames
        return (self.static_correct + self.wall_correct) / max(frames, 1)

    @property
    def velocity_rms(self) -> float:
        errors = self.velocity_errors
        return float(np.sqrt(np.mean(np.square(errors)))) if errors else 0.0

    @property
    def reversal_rms(self) -> float:
        errors = self.reversal_errors
        return float(np.sqrt(np.mean(np.square(errors)))) if errors else 0.0

    @property
    def coverage(self) -> float:
        return self.points_covered / max(self.points, 1)

    @property
    def noise_share(self) -> float:
        return self.noise_points / max(self.points + self.noise_points, 1)


def drive_command(pose: np.ndarray, target: np.ndarray) -> np.ndarray:
    """A waypoint follower: turn towards ``target``, drive at up to 0.2 m/s when facing it."""
    heading_error = np.arctan2(target[1] - pose[1], target[0] - pose[0]) - pose[2]
    heading_error = np.arctan2(np.sin(heading_error), np.cos(heading_error))
    v = 0.2 * max(np.cos(heading_error), 0.0) ** 2
    return np.array([v, np.clip(2.0 * heading_error, -1.5, 1.5)])


def run_env_scene(
    name: str,
    seed: int = 0,
    duration: float = 30.0,
    config: PerceptionConfig | None = None,
    noise_std: float = 0.01,
    warm_up: float = 1.0,
) -> EnvMetrics:
    """Drive scene ``name`` for ``duration`` [s] and score the perception (seeded)."""
    scenario, path = SCENES[name]()
    rng = np.random.default_rng(seed)
    world = World(scenario, TURTLEBOT3_BURGER, rng, control_period=0.1)
    lidar = Lidar(LidarConfig(noise_std=noise_std, dropout_prob=0.005), world)
    perception = LocalPerception(config)
    n = len(world.obstacles)
    moving = np.array([o.is_moving for o in world.obstacles])
    sight = _Sightings(moving)
    previous_velocity = world.obstacle_states()["velocities"]
    metrics = EnvMetrics()
    tolerance = 3 * noise_std
    waypoint = 0
    scan_rng = np.random.default_rng(seed + 1)
    for _ in range(round(duration / world.control_period)):
        pose = world.robot_pose
        target = np.array(path[waypoint % len(path)])
        if np.hypot(*(target - pose[:2])) < 0.15:
            waypoint += 1
        if world.step(drive_command(pose, target)):
            metrics.collided = True
            break
        t = world.time
        truth = world.obstacle_states()
        velocity = truth["velocities"]
        reversed_now = (velocity * previous_velocity).sum(axis=1) < 0.5 * (velocity**2).sum(1)
        sight.last_reversal[reversed_now] = t
        previous_velocity = velocity
        scan = lidar.scan(scan_rng)
        result = perception.update(scan, world.robot_pose, t)
        metrics.times.append(result.diagnostics["time_total"])
        if result.points.shape[0] == 0:
            continue
        owner = np.argmin(outline_distances(world, result.points), axis=1)
        owner[owner == n] = WALLS
        metrics.noise_points += int(np.count_nonzero((result.labels < 0) & (owner != WALLS)))
        sight.score(result, owner, t, warm_up, tolerance, velocity, metrics)
    judged = sight.last_seen - sight.first_seen >= 1.0 - 1e-9
    metrics.moving_seen = int(judged.sum())
    latency = sight.detected[judged] - sight.first_seen[judged]
    metrics.latencies = list(np.where(np.isnan(latency), np.inf, latency))
    names = [o.name for o in scenario.obstacles]
    metrics.latency_by_name = {
        names[i]: float(value)
        for i, value in zip(np.flatnonzero(judged), metrics.latencies, strict=True)
    }
    return metrics


class _Sightings:
    """Per-obstacle sighting times and per-track tracking start, updated per scan."""

    def __init__(self, moving: np.ndarray) -> None:
        n = moving.shape[0]
        self.moving = moving
        self.first_seen, self.last_seen, self.detected = (np.full(n, np.nan) for _ in range(3))
        self.last_reversal = np.full(n, -np.inf)
        self.tracked_since: dict[int, float] = {}
        self.was_dynamic: dict[int, bool] = {}

    def score(
        self,
        result: PerceptionResult,
        owner: np.ndarray,
        t: float,
        warm_up: float,
        tolerance: float,
        velocity: np.ndarray,
        metrics: EnvMetrics,
    ) -> None:
        """Score every cluster of ``result`` against the owner of most of its points."""
        row_of = {int(i): r for r, i in enumerate(result.ids)}
        judged = t >= warm_up - 1e-9
        for label, track_id in enumerate(result.cluster_track_ids):
            members = result.labels == label
            obstacle = int(np.bincount(owner[members] + 1).argmax()) - 1
            row = row_of[int(track_id)]
            dynamic = bool(result.is_dynamic[row])
            flipped = judged and dynamic and not self.was_dynamic.get(int(track_id), False)
            self.was_dynamic[int(track_id)] = dynamic
            if obstacle == WALLS:
                metrics.wall_frames += int(judged)
                metrics.wall_correct += int(judged and not dynamic)
                metrics.wall_flips += int(flipped)
                continue
            # How far each point lies outside its ellipse along the ray from the centre:
            # the radial barrier without clearance, never below the Euclidean distance.
            outside = radial_barrier_values(
                result.points[members], result.ellipses[row : row + 1], 0.0
            )
            outside = np.maximum(outside[:, 0], 0.0)
            metrics.points += int(members.sum())
            metrics.points_covered += int((outside <= tolerance).sum())
            metrics.max_outside = max(metrics.max_outside, float(outside.max()))
            if not self.moving[obstacle]:
                metrics.static_frames += int(judged)
                metrics.static_correct += int(judged and not dynamic)
                metrics.static_flips += int(flipped)
                continue
            if np.isnan(self.first_seen[obstacle]):
                self.first_seen[obstacle] = t
            self.last_seen[obstacle] = t
            if dynamic and np.isnan(self.detected[obstacle]):
                self.detected[obstacle] = t
            since = self.tracked_since.setdefault(int(track_id), t)
            if t >= since + 1.0 - 1e-9:
                error = float(np.hypot(*(result.velocities[row] - velocity[obstacle])))
                if t - self.last_reversal[obstacle] < 1.0:
                    metrics.reversal_errors.append(error)
                else:
                    metrics.velocity_errors.append(error)
