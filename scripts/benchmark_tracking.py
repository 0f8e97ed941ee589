"""Per-scan time of the track stage without registration, numba kernels vs numpy reference.

Both backends process the same scans of ``benchmark_perception.scene_in_view`` (20
obstacles by default, 360 beams, a third moving), interleaved scan by scan so that both
see the same machine load. "track" is ``time_tracking - time_registration`` of the
diagnostics: prediction, association, bookkeeping, motion vote, Kalman update, lifecycle
and the result arrays. Also: the same for scans of random ranges (1 to 4000 beams, the
track cap acting) and their association time at two caps, the first-call (compile)
time of the tracking kernels in a fresh numba cache (``--compile``, a subprocess), the
most tracks at once on the recorded bag (``--bag``), and as the yardstick the time of
``np.add`` on 8 floats. Medians; the machine may be shared, so compare the ratios.
Usage: ``python scripts/benchmark_tracking.py [--obstacles N] [--scans N] [--compile]
[--bag]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import timeit
from pathlib import Path

import numpy as np
from benchmark_perception import scene_in_view, scene_time

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.perception import LocalPerception, PerceptionConfig, read_laser_scans

BACKENDS = ("numba", "numpy")
BAG = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
BAG = BAG / "demo_stationary_simple_environment.bag"


def yardstick() -> float:
    """Median time [s] of ``np.add`` on 8 floats."""
    a, b = np.ones(8), np.ones(8)
    return float(np.median(timeit.repeat(lambda: np.add(a, b), number=1000, repeat=7)) / 1000)


def interleaved(
    scans: list, poses: list, warm_up: int = 10, **config: object
) -> dict[str, dict[str, float]]:
    """Median track time (without registration) and whole-update time per backend [s]."""
    pipelines = {b: LocalPerception(PerceptionConfig(backend=b, **config)) for b in BACKENDS}
    track = {b: [] for b in BACKENDS}
    total = {b: [] for b in BACKENDS}
    capped = 0
    for k, (scan, pose) in enumerate(zip(scans, poses, strict=True)):
        for backend, perception in pipelines.items():
            d = perception.update(scan, pose, 0.1 * k).diagnostics
            if k >= warm_up:
                track[backend].append(d["time_tracking"] - d["time_registration"])
                total[backend].append(d["time_total"])
        capped += d["n_tracks_capped"] + d["n_detections_capped"]
    return {
        b: {"track": float(np.median(track[b])), "total": float(np.median(total[b]))}
        for b in BACKENDS
    } | {"capped": {"count": float(capped)}}


def print_row(name: str, times: dict, unit: float) -> None:
    numba, numpy = times["numba"], times["numpy"]
    print(
        f"{name:>24} track numba {1e6 * numba['track']:8.1f} us ({numba['track'] / unit:6.0f} "
        f"np.add)  numpy {1e6 * numpy['track']:8.1f} us  ratio "
        f"{numpy['track'] / numba['track']:5.1f}   whole update numba "
        f"{1e3 * numba['total']:6.2f} ms numpy {1e3 * numpy['total']:6.2f} ms"
    )


_COMPILE_PROBE = """
import time, numpy as np
from benchmark_perception import scene_in_view, scene_time
from zcbf_gym.perception import LocalPerception, PerceptionConfig, read_laser_scans
scene = scene_in_view(20)
rng = np.random.default_rng(0)
scans = [scene.raycast(t, rng)[0] for t in scene_time(np.arange(40) * 0.1)]
runs = []
for _ in range(2):
    perception = LocalPerception(PerceptionConfig(ellipse_warm_start=True))
    start = time.perf_counter()
    for k, scan in enumerate(scans):
        perception.update(scan, np.zeros(3), 0.1 * k)
    runs.append(time.perf_counter() - start)
print(runs[0], runs[1])
"""


def compile_time() -> None:
    """40 scans of 20 obstacles twice in a fresh process with an empty numba cache: the
    first run compiles every tracking kernel, the second runs them compiled; then the
    same in a process that loads the cache the first one wrote."""
    scripts = str(Path(__file__).resolve().parent)
    with tempfile.TemporaryDirectory() as cache:
        path = os.pathsep.join(filter(None, (scripts, os.environ.get("PYTHONPATH"))))
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=path)
        for label in ("empty cache", "warm cache"):
            out = subprocess.run(
                [sys.executable, "-c", _COMPILE_PROBE],
                env=env,
                capture_output=True,
                text=True,
                check=True,
            )
            first, second = (float(v) for v in out.stdout.split())
            print(
                f"compile, {label}: first 40 scans {first:.2f} s, again {second:.2f} s "
                f"(compile + load ~ {first - second:.2f} s)"
            )


def association_on_random_scans(scans: list, caps: tuple[int, ...] = (64, 128)) -> None:
    """Median and 95th percentile of the association time (numba backend) per cap."""
    for cap in caps:
        perception = LocalPerception(PerceptionConfig(max_tracks=cap))
        times = [
            perception.update(scan, np.zeros(3), 0.1 * k).diagnostics["time_association"]
            for k, scan in enumerate(scans)
        ][2:]
        print(
            f"{'':>24} association, max_tracks {cap}: median {1e3 * np.median(times):.2f} ms, "
            f"p95 {1e3 * np.percentile(times, 95):.2f} ms"
        )


def most_tracks_on_the_bag() -> None:
    """The largest number of tracks at once over the recorded bag (if present)."""
    if not BAG.is_file():
        print(f"bag not found: {BAG}")
        return
    perception = LocalPerception()
    most = max(perception.update(s, np.zeros(3), t).num_tracks for t, s in read_laser_scans(BAG))
    print(f"recorded bag: at most {most} tracks at once")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--obstacles", type=int, default=20)
    parser.add_argument("--scans", type=int, default=300)
    parser.add_argument("--compile", action="store_true")
    parser.add_argument("--bag", action="store_true", help="most tracks on the recorded bag")
    args = parser.parse_args()
    unit = yardstick()
    print(f"yardstick: np.add on 8 floats {1e9 * unit:.0f} ns")
    scene = scene_in_view(args.obstacles)
    rng = np.random.default_rng(args.obstacles)
    times = scene_time(np.arange(args.scans) * scene.scan_period)
    scans = [scene.raycast(t, rng)[0] for t in times]
    poses = [scene.robot_pose(t) for t in times]
    print_row(f"{args.obstacles} obstacles", interleaved(scans, poses), unit)
    rng = np.random.default_rng(0)
    random_scans = []
    for _ in range(args.scans // 3):
        n = int(rng.integers(1, 4001))
        random_scans.append(LaserScan(-np.pi, 2 * np.pi / n, 0.05, 5.0, rng.uniform(0, 6, n)))
    random_times = interleaved(random_scans, [np.zeros(3)] * len(random_scans), warm_up=2)
    print_row("random 1-4000 beams", random_times, unit)
    print(f"{'':>24} cap acted {random_times['capped']['count']:.0f} times (tracks+detections)")
    association_on_random_scans(random_scans)
    print(f"yardstick again: np.add on 8 floats {1e9 * yardstick():.0f} ns")
    if args.compile:
        compile_time()
    if args.bag:
        most_tracks_on_the_bag()


if __name__ == "__main__":
    main()
