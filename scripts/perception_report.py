"""Accuracy of the local perception on synthetic LiDAR scenes with known ground truth.

A numpy ray caster renders circles and boxes, some moving at constant velocity, seen by a
360-beam LiDAR on a robot that drives through the scene (range noise, dropouts). For each
seed and scenario the report prints:

- static: share of track-frames of static obstacles classified static (after 1 s) and
  the number of static -> dynamic flips;
- latency: time from first sight to "dynamic" for each moving obstacle in view for at
  least 1 s (worst case);
- velocity: RMS velocity error of moving obstacles' tracks after 1 s of tracking;
- coverage: share of scan points inside their track's ellipse (within 3 sigma of noise).

The same functions back ``tests/perception/test_pipeline.py``, so the figures printed here
are the ones the tests assert on. ``--env`` adds the same figures on simulator scenes scored
against the env's ground truth (``perception_env_scenes.py``, asserted by
``tests/perception/test_accuracy_env.py``), with wall chunks counted separately.
``--recordings`` adds the section "real recordings" (``perception_recordings.py``): the
shared CARMEN logs and the stationary bag, before (10 Hz defaults) and after (the config
for the recording's scan period and recorded poses), asserted by
``tests/perception/test_recordings.py`` and ``tests/perception/test_rosbag.py``.
``--moving EPISODES`` adds issue #13's targets on a fast robot with every sensor effect on
(``perception_moving_scenes.py``, asserted by ``tests/perception/test_moving_targets.py``).
Usage: ``PYTHONPATH=. python scripts/perception_report.py [--seeds N] [--env]
[--recordings] [--moving EPISODES]``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field

import numpy as np

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.control.barriers import radial_barrier_values
from zcbf_gym.perception.config import PerceptionConfig
from zcbf_gym.perception.pipeline import LocalPerception

SCENARIOS = ("static", "dynamic", "crowded")


@dataclass
class Scene:
    """Obstacles (circles and boxes) moving at constant velocity, and a driving robot.

    Boxes are rows ``[x, y, half_length, half_width, angle]``; circles ``[x, y, radius]``.
    """

    circles: np.ndarray
    circle_velocities: np.ndarray
    boxes: np.ndarray
    box_velocities: np.ndarray
    robot_start: np.ndarray
    robot_speed: float = 0.2
    robot_turn_rate: float = 0.0
    duration: float = 10.0
    scan_period: float = 0.1
    n_beams: int = 360
    range_min: float = 0.12
    range_max: float = 3.5
    range_noise: float = 0.01
    dropout: float = 0.005
    moving: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    @property
    def n_obstacles(self) -> int:
        return self.circles.shape[0] + self.boxes.shape[0]

    def velocities(self) -> np.ndarray:
        """``(n_obstacles, 2)`` [m/s], circles first."""
        return np.concatenate((self.circle_velocities, self.box_velocities))

    def robot_pose(self, t: float) -> np.ndarray:
        """Unicycle at constant speed and turn rate, closed form."""
        x0, y0, th0 = self.robot_start
        v, w = self.robot_speed, self.robot_turn_rate
        if abs(w) < 1e-9:
            return np.array([x0 + v * t * np.cos(th0), y0 + v * t * np.sin(th0), th0])
        th = th0 + w * t
        return np.array(
            [x0 + v / w * (np.sin(th) - np.sin(th0)), y0 - v / w * (np.cos(th) - np.cos(th0)), th]
        )

    def box_corners(self, t: float) -> np.ndarray:
        """``(n_boxes, 4, 2)`` corners at time ``t``."""
        centers = self.boxes[:, :2] + self.box_velocities * t
        local = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float)
        half = self.boxes[:, None, 2:4] * local[None]
        c, s = np.cos(self.boxes[:, 4]), np.sin(self.boxes[:, 4])
        rot = np.stack((np.stack((c, -s), -1), np.stack((s, c), -1)), -2)
        return centers[:, None, :] + np.einsum("nij,nkj->nki", rot, half)

    def raycast(self, t: float, rng: np.random.Generator) -> tuple[LaserScan, np.ndarray]:
        """The scan at ``t`` and the obstacle hit by each beam (-1: none)."""
        pose = self.robot_pose(t)
        angle_increment = 2 * np.pi / self.n_beams
        phi = pose[2] + angle_increment * np.arange(self.n_beams)
        d = np.column_stack((np.cos(phi), np.sin(phi)))
        o = pose[:2]
        rel = self.circles[:, :2] + self.circle_velocities * t - o
        proj = d @ rel.T
        disc = self.circles[:, 2] ** 2 - ((rel * rel).sum(1) - proj**2)
        with np.errstate(invalid="ignore"):
            s_circle = proj - np.sqrt(disc)
        s_circle = np.where((disc >= 0) & (s_circle > 0), s_circle, np.inf)
        corners = self.box_corners(t)
        p = corners.reshape(-1, 2)
        e = np.roll(corners, -1, axis=1).reshape(-1, 2) - p
        denominator = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
        w = p - o
        with np.errstate(divide="ignore", invalid="ignore"):
            s_seg = (w[None, :, 0] * e[None, :, 1] - w[None, :, 1] * e[None, :, 0]) / denominator
            u = (w[None, :, 0] * d[:, None, 1] - w[None, :, 1] * d[:, None, 0]) / denominator
        s_seg = np.where((u >= 0) & (u <= 1) & (s_seg > 0), s_seg, np.inf)
        s_box = s_seg.reshape(self.n_beams, -1, 4).min(axis=2)
        s_all = np.concatenate((s_circle, s_box), axis=1)
        hit = np.argmin(s_all, axis=1) if s_all.shape[1] else np.zeros(self.n_beams, int)
        ranges = (
            s_all[np.arange(self.n_beams), hit] if s_all.shape[1] else np.full(self.n_beams, np.inf)
        )
        hit = np.where(np.isfinite(ranges) & (ranges <= self.range_max), hit, -1)
        ranges = ranges + rng.normal(scale=self.range_noise, size=self.n_beams)
        ranges[hit < 0] = np.inf
        ranges[rng.random(self.n_beams) < self.dropout] = np.nan
        scan = LaserScan(0.0, angle_increment, self.range_min, self.range_max, ranges)
        return scan, hit


def _place(
    rng: np.random.Generator,
    scene_path: np.ndarray,
    placed: list[tuple[np.ndarray, float]],
    radius: float,
    velocity: np.ndarray,
    times: np.ndarray,
    area: float,
) -> np.ndarray | None:
    """A start point whose trajectory keeps clear of the robot path and of the others."""
    for _ in range(200):
        start = rng.uniform(-area, area, size=2)
        path = start + velocity * times[:, None]
        if np.min(np.hypot(*(path - scene_path).T)) < radius + 0.5:
            continue
        if all(np.min(np.hypot(*(path - q).T)) >= radius + r + 0.35 for q, r in placed):
            placed.append((path, radius))
            return start
    return None


def make_scene(name: str, seed: int) -> Scene:
    """A reproducible scene: ``static`` (8 still obstacles), ``dynamic`` (6 still + 3
    moving at 0.2-0.6 m/s) or ``crowded`` (12 still + 6 moving); the robot drives at
    0.2 m/s with a random gentle turn."""
    rng = np.random.default_rng(seed)
    n_static, n_moving = {"static": (8, 0), "dynamic": (6, 3), "crowded": (12, 6)}[name]
    duration, scan_period = 10.0, 0.1
    times = np.arange(0.0, duration + 1e-9, scan_period)
    heading = rng.uniform(-np.pi, np.pi)
    start = np.array([-1.0 * np.cos(heading), -1.0 * np.sin(heading), heading])
    scene = Scene(
        np.zeros((0, 3)),
        np.zeros((0, 2)),
        np.zeros((0, 5)),
        np.zeros((0, 2)),
        start,
        robot_turn_rate=rng.uniform(-0.15, 0.15),
        duration=duration,
        scan_period=scan_period,
    )
    robot_path = np.array([scene.robot_pose(t)[:2] for t in times])
    placed: list[tuple[np.ndarray, float]] = []
    circles, circle_v, boxes, box_v, moving = [], [], [], [], []
    for i in range(n_static + n_moving):
        is_moving = i >= n_static
        speed = rng.uniform(0.2, 0.6) if is_moving else 0.0
        direction = rng.uniform(-np.pi, np.pi)
        velocity = speed * np.array([np.cos(direction), np.sin(direction)])
        is_circle = rng.random() < 0.5
        if is_circle:
            size = np.array([rng.uniform(0.1, 0.35)])
            radius = float(size[0])
        else:
            size = np.array([rng.uniform(0.1, 0.4), rng.uniform(0.05, 0.25), rng.uniform(-3, 3)])
            radius = float(np.hypot(size[0], size[1]))
        at = _place(rng, robot_path, placed, radius, velocity, times, area=3.0)
        if at is None:
            continue
        target = (circles, circle_v) if is_circle else (boxes, box_v)
        target[0].append(np.concatenate((at, size)))
        target[1].append(velocity)
        moving.append((is_circle, is_moving))
    scene.circles = np.array(circles).reshape(-1, 3)
    scene.circle_velocities = np.array(circle_v).reshape(-1, 2)
    scene.boxes = np.array(boxes).reshape(-1, 5)
    scene.box_velocities = np.array(box_v).reshape(-1, 2)
    scene.moving = np.array(
        [m for c, m in moving if c] + [m for c, m in moving if not c], dtype=bool
    )
    return scene


@dataclass
class SceneMetrics:
    """Figures of one run (see the module docstring)."""

    static_frames: int = 0
    static_correct: int = 0
    flips: int = 0
    latencies: list[float] = field(default_factory=list)
    velocity_errors: list[float] = field(default_factory=list)
    points: int = 0
    points_covered: int = 0
    max_outside: float = 0.0
    times: list[float] = field(default_factory=list)

    @property
    def static_share(self) -> float:
        return self.static_correct / max(self.static_frames, 1)

    @property
    def velocity_rms(self) -> float:
        return (
            float(np.sqrt(np.mean(np.square(self.velocity_errors))))
            if self.velocity_errors
            else 0.0
        )

    @property
    def coverage(self) -> float:
        return self.points_covered / max(self.points, 1)


def run_scene(
    scene: Scene, config: PerceptionConfig | None = None, seed: int = 0, warm_up: float = 1.0
) -> SceneMetrics:
    """Run the pipeline over the scene and score it against the ground truth."""
    rng = np.random.default_rng(seed + 1000)
    perception = LocalPerception(config)
    metrics = SceneMetrics()
    first_seen = np.full(scene.n_obstacles, np.nan)
    last_seen = np.full(scene.n_obstacles, np.nan)
    detected = np.full(scene.n_obstacles, np.nan)
    tracked_since: dict[int, float] = {}
    velocities = scene.velocities()
    was_dynamic: dict[int, bool] = {}
    tolerance = 3 * scene.range_noise
    for t in np.arange(0.0, scene.duration + 1e-9, scene.scan_period):
        scan, hit = scene.raycast(t, rng)
        result = perception.update(scan, scene.robot_pose(t), float(t))
        metrics.times.append(result.diagnostics["time_total"])
        truth = hit[scan.valid_mask()]
        row_of = {int(i): r for r, i in enumerate(result.ids)}
        for label, track_id in enumerate(result.cluster_track_ids):
            members = result.labels == label
            owners = truth[members]
            owners = owners[owners >= 0]
            if owners.size == 0:
                continue
            obstacle = int(np.bincount(owners).argmax())
            row = row_of.get(int(track_id))
            if row is None:  # the track was dropped in this very step (cannot happen)
                continue
            dynamic = bool(result.is_dynamic[row])
            # How far each point lies outside its ellipse along the ray from the centre:
            # the radial barrier without clearance, never below the Euclidean distance.
            outside = radial_barrier_values(
                result.points[members], result.ellipses[row : row + 1], 0.0
            )
            outside = np.maximum(outside[:, 0], 0.0)
            metrics.points += int(members.sum())
            metrics.points_covered += int((outside <= tolerance).sum())
            metrics.max_outside = max(metrics.max_outside, float(outside.max()))
            if scene.moving[obstacle]:
                if np.isnan(first_seen[obstacle]):
                    first_seen[obstacle] = t
                last_seen[obstacle] = t
                if dynamic and np.isnan(detected[obstacle]):
                    detected[obstacle] = t
                since = tracked_since.setdefault(int(track_id), t)
                if t >= since + 1.0 - 1e-9:
                    error = result.velocities[row] - velocities[obstacle]
                    metrics.velocity_errors.append(float(np.hypot(*error)))
            else:
                if dynamic and not was_dynamic.get(int(track_id), False):
                    metrics.flips += 1
                if t >= warm_up - 1e-9:
                    metrics.static_frames += 1
                    metrics.static_correct += int(not dynamic)
            was_dynamic[int(track_id)] = dynamic
    # Only obstacles in view for at least 1 s can be judged on "dynamic within 1 s".
    judged = last_seen - first_seen >= 1.0 - 1e-9
    metrics.latencies = list(
        np.where(np.isnan(detected[judged]), np.inf, detected[judged] - first_seen[judged])
    )
    return metrics


def report_env(seeds: int) -> None:
    """The figures on simulator scenes (imports ``zcbf_gym.envs``, so only when asked)."""
    from perception_env_scenes import SCENES, run_env_scene

    print(
        f"{'env scene':>15} {'seed':>4} {'static %':>8} {'walls %':>8} {'flips':>5} {'moving':>6} "
        f"{'latency max [s]':>15} {'v RMS':>6} {'v RMS rev':>9} {'covered %':>9} "
        f"{'noise %':>7} {'median [ms]':>11}"
    )
    for name in SCENES:
        for seed in range(seeds):
            m = run_env_scene(name, seed)
            latency = max(m.latencies) if m.latencies else float("nan")
            print(
                f"{name:>15} {seed:>4} {100 * m.static_share:8.2f} {100 * m.wall_share:8.2f} "
                f"{m.static_flips + m.wall_flips:5d} {m.moving_seen:6d} {latency:15.2f} "
                f"{m.velocity_rms:6.3f} "
                f"{m.reversal_rms:9.3f} {100 * m.coverage:9.2f} {100 * m.noise_share:7.2f} "
                f"{1e3 * np.median(m.times):11.3f}" + ("  COLLIDED" if m.collided else "")
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--env", action="store_true", help="also score simulator scenes")
    parser.add_argument(
        "--recordings", action="store_true", help="also replay the shared real recordings"
    )
    parser.add_argument(
        "--moving",
        type=int,
        default=0,
        metavar="EPISODES",
        help="also score issue #13's fast-robot scenes (every sensor effect on) over "
        "EPISODES seeds",
    )
    args = parser.parse_args()
    header = (
        f"{'scenario':>9} {'seed':>4} {'static %':>8} {'flips':>5} {'latency max [s]':>15} "
        f"{'v RMS [m/s]':>11} {'covered %':>9} {'max out [m]':>11} {'median [ms]':>11}"
    )
    print(header)
    for name in SCENARIOS:
        for seed in range(args.seeds):
            m = run_scene(make_scene(name, seed), seed=seed)
            latency = max(m.latencies) if m.latencies else float("nan")
            print(
                f"{name:>9} {seed:>4} {100 * m.static_share:8.2f} {m.flips:5d} {latency:15.2f} "
                f"{m.velocity_rms:11.3f} {100 * m.coverage:9.2f} {m.max_outside:11.3f} "
                f"{1e3 * np.median(m.times):11.3f}"
            )
    if args.env:
        report_env(args.seeds)
    if args.recordings:
        from perception_recordings import report_recordings

        report_recordings()
    if args.moving:
        from perception_moving_scenes import report_moving

        report_moving(args.moving)


if __name__ == "__main__":
    main()
