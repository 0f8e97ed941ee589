"""Per-scan time of LocalPerception for 1-50 obstacles in view (360 beams), and its parts.

For each obstacle count the same scans run through the default pipeline ("fast"
clustering and ellipses; stage medians, and the registration part of the tracking stage)
and through the reference one (scikit-learn DBSCAN + textbook
Khachiyan ellipses); the ratio is printed. A third of the obstacles move, so the Kalman
path runs too. Also: the batched Kalman filter against one filterpy KalmanFilter per
track (the gain that justifies ``zcbf_gym.perception.kalman``), a 30x30 Hungarian
assignment, and the per-scan time on the recorded bag (512 beams) when it is available.

Timings are medians of wall-clock time; the machine may be shared, so treat them as rough.
``--no-reference`` skips the reference pipeline (minutes) to time the default one alone.
Usage: ``python scripts/benchmark_perception.py [--scans N] [--no-reference]``.
"""

from __future__ import annotations

import argparse
import timeit
from pathlib import Path

import numpy as np
from filterpy.kalman import KalmanFilter
from perception_report import Scene
from scipy.optimize import linear_sum_assignment

from zcbf_gym.perception import LocalPerception, PerceptionConfig, kalman, read_laser_scans

BAG = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
BAG = BAG / "demo_stationary_simple_environment.bag"
REFERENCE = PerceptionConfig(clustering_method="sklearn", ellipse_method="khachiyan")


#: Moving obstacles turn round every this many seconds, so that they stay in view however
#: many scans run (at constant velocity the one obstacle of the 1-obstacle case left the
#: 3.5 m range after ~10 s and the row timed an empty scan).
TURN_PERIOD = 1.0


def scene_in_view(n_obstacles: int, seed: int = 0) -> Scene:
    """``n`` circles (r = 0.1 m) in the annulus 0.8-3.3 m around a robot at the origin,
    0.45 m apart; every third one moves at 0.3 m/s (back and forth, see
    :func:`scene_time`)."""
    rng = np.random.default_rng(seed)
    centers: list[np.ndarray] = []
    while len(centers) < n_obstacles:
        radius, angle = rng.uniform(0.8, 3.3), rng.uniform(-np.pi, np.pi)
        c = radius * np.array([np.cos(angle), np.sin(angle)])
        if all(np.hypot(*(c - q)) >= 0.45 for q in centers):
            centers.append(c)
    circles = np.column_stack((np.array(centers), np.full(n_obstacles, 0.1)))
    heading = rng.uniform(-np.pi, np.pi, size=n_obstacles)
    velocities = 0.3 * np.column_stack((np.cos(heading), np.sin(heading)))
    velocities[np.arange(n_obstacles) % 3 != 0] = 0.0
    return Scene(
        circles, velocities, np.zeros((0, 5)), np.zeros((0, 2)), np.zeros(3), robot_speed=0.0
    )


def scene_time(t: np.ndarray) -> np.ndarray:
    """Scene time of scan time ``t`` [s]: a triangle wave, so each moving obstacle shuttles
    0.3 m back and forth. Warping time is enough because the robot stands still: only the
    obstacles' positions depend on it."""
    phase = np.mod(t, 2 * TURN_PERIOD)
    return np.where(phase < TURN_PERIOD, phase, 2 * TURN_PERIOD - phase)


def time_pipeline(config: PerceptionConfig, scans: list, poses: np.ndarray) -> tuple[float, dict]:
    """Median total and per-stage time [s] per scan (the first 10 scans are warm-up)."""
    perception = LocalPerception(config)
    records = []
    for k, (scan, pose) in enumerate(zip(scans, poses, strict=True)):
        result = perception.update(scan, pose, 0.1 * k)
        if k >= 10:
            records.append(result.diagnostics)
    stages = {
        key: float(np.median([r[key] for r in records])) for key in records[0] if "time" in key
    }
    stages["n_clusters"] = float(np.median([r["n_clusters"] for r in records]))
    return stages["time_total"], stages


def bench_obstacles(n_scans: int, reference_too: bool = True) -> None:
    print(f"pipeline per scan, 360 beams, {n_scans} scans; default vs sklearn + khachiyan")
    print(
        f"{'obstacles':>9} {'clusters':>8} {'default [ms]':>12} {'cluster':>8} {'segment':>8} "
        f"{'ellipse':>8} {'track':>8} {'of it reg.':>10} {'reference [ms]':>14} {'ratio':>6}"
    )
    for n in (1, 5, 10, 20, 50):
        scene = scene_in_view(n)
        rng = np.random.default_rng(n)
        times = scene_time(np.arange(n_scans) * scene.scan_period)
        scans = [scene.raycast(t, rng)[0] for t in times]
        poses = np.array([scene.robot_pose(t) for t in times])
        fast, stages = time_pipeline(PerceptionConfig(), scans, poses)
        reference = time_pipeline(REFERENCE, scans, poses)[0] if reference_too else np.nan
        print(
            f"{n:9d} {stages['n_clusters']:8.0f} {1e3 * fast:12.3f} "
            f"{1e3 * stages['time_clustering']:8.3f} {1e3 * stages['time_segmentation']:8.3f} "
            f"{1e3 * stages['time_ellipses']:8.3f} {1e3 * stages['time_tracking']:8.3f} "
            f"{1e3 * stages['time_registration']:10.3f} {1e3 * reference:14.3f} "
            f"{reference / fast:6.1f}"
        )


def bench_kalman(n_tracks: int = 20, repeats: int = 300) -> None:
    rng = np.random.default_rng(0)
    F = kalman.transition_matrix(0.1)
    Q = kalman.process_noise(0.1, 0.05, 0.01, 0.5)
    x = rng.normal(size=(n_tracks, kalman.STATE_DIM))
    P = np.broadcast_to(np.eye(kalman.STATE_DIM), (n_tracks, 9, 9)).copy()
    z = rng.normal(size=(n_tracks, kalman.MEASUREMENT_DIM))
    R = kalman.measurement_noise(np.abs(z) + 0.1, 0.04, 0.03, 0.1)
    filters = []
    for i in range(n_tracks):
        kf = KalmanFilter(dim_x=kalman.STATE_DIM, dim_z=kalman.MEASUREMENT_DIM)
        kf.x, kf.P, kf.F, kf.Q = x[i].reshape(-1, 1).copy(), P[i].copy(), F, Q
        kf.H = kalman.measurement_matrix()
        filters.append(kf)

    def batched() -> None:
        xp, Pp = kalman.batch_predict(x, P, F, Q)
        kalman.batch_update(xp, Pp, z, R)

    def per_track() -> None:
        for i, kf in enumerate(filters):
            kf.predict()
            kf.update(z[i], R=R[i])
            kf.P = P[i].copy()  # keep the filters from converging between repeats

    t_batched = np.median(timeit.repeat(batched, number=1, repeat=repeats))
    t_filterpy = np.median(timeit.repeat(per_track, number=1, repeat=repeats))
    print(
        f"kalman predict+update, {n_tracks} tracks: batched {1e6 * t_batched:.1f} us "
        f"({1e6 * t_batched / n_tracks:.1f} us/track), filterpy {1e6 * t_filterpy:.1f} us "
        f"({1e6 * t_filterpy / n_tracks:.1f} us/track), ratio {t_filterpy / t_batched:.1f}"
    )
    cost = rng.uniform(size=(30, 30))
    t_hungarian = np.median(
        timeit.repeat(lambda: linear_sum_assignment(cost), number=1, repeat=1000)
    )
    print(f"hungarian 30x30: {1e6 * t_hungarian:.1f} us")


def bench_bag(reference_too: bool = True) -> None:
    if not BAG.is_file():
        print(f"recorded bag: skipped ({BAG} missing)")
        return
    data = list(read_laser_scans(BAG))
    configs = [("default", PerceptionConfig()), ("reference", REFERENCE)]
    for name, config in configs if reference_too else configs[:1]:
        perception = LocalPerception(config)
        totals = [
            perception.update(scan, np.zeros(3), t).diagnostics["time_total"] for t, scan in data
        ]
        median, p95 = np.median(totals), np.percentile(totals, 95)
        print(
            f"recorded bag ({len(data)} scans, 512 beams), {name}: median "
            f"{1e3 * median:.3f} ms, 95th percentile {1e3 * p95:.3f} ms"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scans", type=int, default=110)
    parser.add_argument(
        "--no-reference", action="store_true", help="skip the (slow) reference pipeline"
    )
    args = parser.parse_args()
    bench_obstacles(args.scans, not args.no_reference)
    bench_kalman()
    bench_bag(not args.no_reference)


if __name__ == "__main__":
    main()
