"""Per-scan time of LocalPerception, numba and numpy backends side by side, and its parts.

Sections, all in one run so that the ratios compare like with like:

- compile: the first scan of a fresh process minus the median scan, and ``kernel_stats()``
  totals, once with an empty numba cache (what a first install pays) and once with the
  cache this run's kernels are stored in (what every later process pays). Each runs in a
  subprocess, because a process compiles a kernel only once.
- obstacles: 360 beams, 1/5/10/20/50 obstacles in view (a third moving, so the Kalman path
  runs): per backend the median scan and the median of each stage, then numpy/numba per
  stage, and ``t(50) / t(1)`` per backend. The backends see the same scans, interleaved
  scan by scan (each has its own LocalPerception), so machine load hits both alike.
- the recorded bag (1265 scans, 512 beams) when it is available: median and p95 per backend.
- random-point scans: 360 and 4000 beams of uniformly random ranges, the worst case for the
  clustering and the tracker: median / p99 / max per call, final and largest track count.
  A row stops early after ``--random-budget`` seconds (it prints how many scans ran).
- the batched Kalman filter against filterpy, and a 30x30 Hungarian assignment.

Beside the wall-clock medians the tables give the median process CPU time of a call ("cpu"):
on a loaded shared machine a process waits for a core in the middle of many millisecond
calls, which inflates wall-clock medians (the stage medians then no longer add up to the
total) but not CPU time. Every section prints the yardstick (one ``np.add`` on 8 floats,
same run). ``--reference``
adds the sklearn DBSCAN + textbook Khachiyan pipeline (numpy backend) to the obstacle table
(minutes).

    python scripts/benchmark_perception.py [--scans 110] [--random-scans 300]
        [--random-budget 60] [--bag PATH] [--reference] [--skip compile bag ...]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import timeit
from pathlib import Path
from time import perf_counter, process_time

import numpy as np
from bench_common import add8_yardstick, format_jit_totals, jit_totals, random_point_scan
from filterpy.kalman import KalmanFilter
from perception_report import Scene
from scipy.optimize import linear_sum_assignment

import zcbf_gym
from zcbf_gym.perception import LocalPerception, PerceptionConfig, kalman, read_laser_scans

REPO = Path(__file__).resolve().parents[1]
BAG = REPO / ".." / "shared" / "data" / "demo_stationary_simple_environment.bag"
BACKENDS = ("numba", "numpy")
REFERENCE = PerceptionConfig(
    backend="numpy", clustering_method="sklearn", ellipse_method="khachiyan"
)
STAGES = ("time_total", "cpu_total", "time_clustering", "time_segmentation", "time_ellipses",
          "time_tracking", "time_registration")  # fmt: skip
STAGE_HEADERS = ("total", "cpu total", "cluster", "segment", "ellipse", "track", "of it reg.")
WARM_UP = 10  # scans that build the tracks (and compile) before timing starts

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


def scene_scans(n_obstacles: int, n_scans: int) -> tuple[list, np.ndarray]:
    scene = scene_in_view(n_obstacles)
    rng = np.random.default_rng(n_obstacles)
    times = scene_time(np.arange(n_scans) * scene.scan_period)
    scans = [scene.raycast(t, rng)[0] for t in times]
    return scans, np.array([scene.robot_pose(t) for t in times])


def interleaved(
    configs: dict[str, PerceptionConfig],
    scans: list,
    poses: np.ndarray,
    budget: float = np.inf,
    times: np.ndarray | None = None,
) -> dict:
    """Per config: the diagnostics of every scan, the configs run alternately per scan.

    Each record gains ``cpu_total``, the process CPU time of the call [s]: unlike the wall
    times of the diagnostics it leaves out the time the process waited for a core, which
    on a loaded shared machine can dominate a millisecond call. Stops after the scan during
    which ``budget`` [s] of wall time ran out (the random-point scans can take seconds each).
    ``times`` are the scan times [s] (default 0.1 s apart).
    """
    pipelines = {name: LocalPerception(config) for name, config in configs.items()}
    records: dict[str, list[dict]] = {name: [] for name in configs}
    times = 0.1 * np.arange(len(scans)) if times is None else times
    start = perf_counter()
    for scan, pose, t in zip(scans, poses, times, strict=True):
        for name, perception in pipelines.items():
            cpu = process_time()
            diagnostics = perception.update(scan, pose, t).diagnostics
            records[name].append({**diagnostics, "cpu_total": process_time() - cpu})
        if perf_counter() - start > budget:
            break
    return records


def stage_medians(records: list[dict]) -> dict[str, float]:
    timed = records[WARM_UP:]
    medians = {key: float(np.median([r[key] for r in timed])) for key in STAGES}
    medians["n_clusters"] = float(np.median([r["n_clusters"] for r in timed]))
    return medians


def bench_obstacles(n_scans: int, reference: bool) -> None:
    print(f"\n## obstacles in view: 360 beams, {n_scans} scans, stage medians [ms]")
    print(f"yardstick np.add on 8 floats: {1e6 * add8_yardstick():.2f} us")
    header = " ".join(f"{h:>10}" for h in STAGE_HEADERS)
    print(f"{'obstacles':>9} {'clusters':>8} {'backend':>10} {header}")
    configs = {name: PerceptionConfig(backend=name) for name in BACKENDS}
    if reference:
        configs["reference"] = REFERENCE
    totals: dict[str, dict[int, tuple[float, float]]] = {name: {} for name in configs}
    for n in (1, 5, 10, 20, 50):
        records = interleaved(configs, *scene_scans(n, n_scans))
        medians = {name: stage_medians(r) for name, r in records.items()}
        for name, m in medians.items():
            totals[name][n] = m["time_total"], m["cpu_total"]
            cells = " ".join(f"{1e3 * m[key]:10.3f}" for key in STAGES)
            print(f"{n:9d} {m['n_clusters']:8.0f} {name:>10} {cells}")
        ratios = " ".join(
            f"{medians['numpy'][key] / medians['numba'][key]:10.2f}"
            if medians["numba"][key] > 0
            else f"{'-':>10}"
            for key in STAGES
        )
        print(f"{n:9d} {'':8} {'numpy/numba':>10} {ratios}")
    growth = ", ".join(
        f"{name} {t[50][0] / t[1][0]:.2f} (cpu {t[50][1] / t[1][1]:.2f})"
        for name, t in totals.items()
    )
    print(f"t(50) / t(1): {growth}")


def bench_bag(bag: Path) -> None:
    print("\n## recorded bag")
    if not bag.is_file():
        print(f"skipped ({bag} missing; see --bag)")
        return
    stamps, scans = zip(*read_laser_scans(bag), strict=True)
    configs = {name: PerceptionConfig(backend=name) for name in BACKENDS}
    records = interleaved(configs, list(scans), np.zeros((len(scans), 3)), times=stamps)
    print(f"yardstick np.add on 8 floats: {1e6 * add8_yardstick():.2f} us")
    medians = {}
    for name, rows in records.items():
        wall = [r["time_total"] for r in rows[WARM_UP:]]
        cpu = [r["cpu_total"] for r in rows[WARM_UP:]]
        median, p95 = np.percentile(wall, [50, 95])
        medians[name] = median, np.median(cpu)
        print(f"{len(scans)} scans, 512 beams, {name:>5}: median {1e3 * median:.3f} ms, "
              f"p95 {1e3 * p95:.3f} ms, cpu median {1e3 * medians[name][1]:.3f} ms")  # fmt: skip
    print(f"numpy/numba (medians): {medians['numpy'][0] / medians['numba'][0]:.2f} "
          f"(cpu {medians['numpy'][1] / medians['numba'][1]:.2f})")  # fmt: skip


def bench_random_points(n_scans: int, budget: float) -> None:
    print(
        f"\n## random-point scans: uniform ranges, up to {n_scans} scans or {budget:.0f} s "
        "per row, per call [ms] (timed after the first 10 scans)"
    )
    print(f"yardstick np.add on 8 floats: {1e6 * add8_yardstick():.2f} us")
    print(f"{'beams':>6} {'backend':>7} {'scans':>6} {'median':>9} {'p99':>9} {'max':>9} "
          f"{'cpu median':>10} {'tracks end':>10} {'tracks max':>10}")  # fmt: skip
    for n_beams in (360, 4000):
        rng = np.random.default_rng(n_beams)
        scans = [random_point_scan(rng, n_beams) for _ in range(n_scans)]
        records = interleaved(
            {name: PerceptionConfig(backend=name) for name in BACKENDS},
            scans,
            np.zeros((n_scans, 3)),
            budget,
        )
        for name, rows in records.items():
            times = 1e3 * np.array([r["time_total"] for r in rows[WARM_UP:] or rows])
            cpu = 1e3 * np.median([r["cpu_total"] for r in rows[WARM_UP:] or rows])
            tracks = [r["n_tracks"] for r in rows]
            print(f"{n_beams:6d} {name:>7} {len(rows):6d} {np.median(times):9.3f} "
                  f"{np.percentile(times, 99):9.3f} {times.max():9.3f} {cpu:10.3f} "
                  f"{tracks[-1]:10d} {max(tracks):10d}")  # fmt: skip


def compile_probe() -> None:
    """Child process: time the first scans of a fresh process, print JSON."""
    scans, poses = scene_scans(20, 40)
    perception = LocalPerception(PerceptionConfig(backend=os.environ["BENCH_BACKEND"]))
    times = []
    for k, (scan, pose) in enumerate(zip(scans, poses, strict=True)):
        start = perf_counter()
        perception.update(scan, pose, 0.1 * k)
        times.append(perf_counter() - start)
    first, median = times[0], float(np.median(times[WARM_UP:]))
    print(json.dumps({"first": first, "median": median, **jit_totals()}))


def run_probe(backend: str, cache_dir: str | None) -> dict:
    # The child imports the same copy of the package as this process.
    package_root = Path(zcbf_gym.__file__).resolve().parents[1]
    env = {**os.environ, "BENCH_BACKEND": backend, "PYTHONPATH": str(package_root)}
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run(
        [sys.executable, __file__, "--compile-probe"],
        env=env, check=True, capture_output=True, text=True,
    )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def bench_compile() -> None:
    print("\n## compile: first scan of a fresh process (20 obstacles) minus the median scan")
    print(f"yardstick np.add on 8 floats: {1e6 * add8_yardstick():.2f} us")
    with tempfile.TemporaryDirectory() as empty:
        cases = [("numba", "empty cache", empty), ("numba", "default cache", None),
                 ("numba", "default cache again", None), ("numpy", "-", None)]  # fmt: skip
        for backend, label, cache in cases:
            probe = run_probe(backend, cache)
            print(f"{backend:>5}, {label:<19}: first {1e3 * probe['first']:9.1f} ms, "
                  f"first - median {1e3 * (probe['first'] - probe['median']):9.1f} ms; "
                  f"{format_jit_totals(probe)}")  # fmt: skip


def bench_kalman(n_tracks: int = 20, repeats: int = 300) -> None:
    print("\n## kalman and hungarian")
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scans", type=int, default=110, help="scans per obstacle count")
    parser.add_argument("--random-scans", type=int, default=300, help="scans per beam count")
    parser.add_argument("--random-budget", type=float, default=60.0,
                        help="wall time [s] per random-point row (both backends)")  # fmt: skip
    parser.add_argument("--bag", type=Path, default=BAG, help="the recorded ROS bag")
    parser.add_argument(
        "--reference", action="store_true", help="add sklearn + khachiyan (minutes)"
    )
    parser.add_argument("--skip", nargs="*", default=[],
                        choices=["compile", "obstacles", "bag", "random", "kalman"])  # fmt: skip
    parser.add_argument("--compile-probe", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.compile_probe:
        compile_probe()
        return
    if args.scans <= WARM_UP or args.random_scans <= WARM_UP:
        parser.error(f"--scans and --random-scans must exceed the {WARM_UP} warm-up scans")
    sections = {
        "compile": bench_compile,
        "obstacles": lambda: bench_obstacles(args.scans, args.reference),
        "bag": lambda: bench_bag(args.bag),
        "random": lambda: bench_random_points(args.random_scans, args.random_budget),
        "kalman": bench_kalman,
    }
    for name, section in sections.items():
        if name not in args.skip:
            section()
    print(f"\nthis process: {format_jit_totals(jit_totals())}")


if __name__ == "__main__":
    main()
