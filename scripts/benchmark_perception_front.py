"""Per-scan time of the front of the perception pipeline, numba kernels vs numpy reference.

The front is everything of ``LocalPerception.update`` before the ellipses: scan to world
points (with the NaN/inf counts and the beam bearings), DBSCAN ("fast" method) and the
cluster splitting. The scans are those of ``scripts/benchmark_perception.py`` (360 beams,
circles of 0.1 m in view, a third of them moving). Both backends run on the same scans,
interleaved scan by scan, and their labels are checked equal; each figure is the median
over scans of the best of ``--repeats`` runs. ``np.add`` on 8 floats is printed as the
yardstick of the machine's speed at the moment.

The first-call time (compiling, or loading the on-disk cache) is measured in fresh
processes: once with an empty numba cache directory, once with the one it filled.
Usage: ``python scripts/benchmark_perception_front.py [--obstacles 20] [--scans 200]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from time import perf_counter

import numpy as np
from benchmark_perception import scene_in_view, scene_time

from zcbf_gym.perception import PerceptionConfig
from zcbf_gym.perception.clustering import cluster_points
from zcbf_gym.perception.kernels.scan import world_points
from zcbf_gym.perception.segmentation import beam_bearings, split_clusters

CONFIG = PerceptionConfig()

FIRST_CALL = """
from time import perf_counter
import numpy as np
start = perf_counter()
from zcbf_gym.perception.clustering import cluster_points
from zcbf_gym.perception.kernels.scan import world_points
from zcbf_gym.perception.segmentation import split_clusters
imported = perf_counter()
ranges = np.linspace(1.0, 2.0, 360)
points, bearings, _, _ = world_points(ranges, 0.0, 0.0175, 0.1, 3.5, np.zeros(3))
labels = cluster_points(points, 0.15, 3)
split_clusters(points, labels, bearings, 1.0, 0.15)
print(imported - start, perf_counter() - imported)
"""


def front_numpy(scan, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float, float]:
    """The reference front; returns the labels and the three stage times [s]."""
    start = perf_counter()
    ranges = scan.ranges
    int(np.count_nonzero(np.isnan(ranges)))
    int(np.count_nonzero(np.isinf(ranges)))
    points = scan.to_points(pose)
    bearings = beam_bearings(scan.angles[scan.valid_mask()], pose[2])
    t_points = perf_counter()
    labels = cluster_points(
        points, CONFIG.neighbour_distance, CONFIG.min_points, "fast", backend="numpy"
    )
    t_cluster = perf_counter()
    split, _ = split_clusters(
        points, labels, bearings, CONFIG.max_segment_length, CONFIG.neighbour_distance, "numpy"
    )
    end = perf_counter()
    return labels, split, t_points - start, t_cluster - t_points, end - t_cluster


def front_numba(scan, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float, float]:
    """The compiled front, called as the pipeline calls it."""
    start = perf_counter()
    points, bearings, _, _ = world_points(
        scan.ranges, scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max, pose
    )
    t_points = perf_counter()
    labels = cluster_points(
        points, CONFIG.neighbour_distance, CONFIG.min_points, "fast", backend="numba"
    )
    t_cluster = perf_counter()
    split, _ = split_clusters(
        points, labels, bearings, CONFIG.max_segment_length, CONFIG.neighbour_distance, "numba"
    )
    end = perf_counter()
    return labels, split, t_points - start, t_cluster - t_points, end - t_cluster


def yardstick() -> float:
    """Best time [s] of ``np.add`` on 8 floats."""
    a, b, out = np.ones(8), np.ones(8), np.empty(8)
    best = np.inf
    for _ in range(200):
        start = perf_counter()
        np.add(a, b, out=out)
        best = min(best, perf_counter() - start)
    return best


def bench(n_obstacles: int, n_scans: int, repeats: int) -> None:
    scene = scene_in_view(n_obstacles)
    rng = np.random.default_rng(n_obstacles)
    times = scene_time(np.arange(n_scans) * scene.scan_period)
    scans = [scene.raycast(t, rng)[0] for t in times]
    poses = [np.asarray(scene.robot_pose(t), dtype=np.float64) for t in times]
    front_numba(scans[0], poses[0])  # compile (or load from the cache) before timing
    stages = {"numpy": [], "numba": []}
    for scan, pose in zip(scans, poses, strict=True):
        best = {}
        for _ in range(repeats):
            for name, front in (("numpy", front_numpy), ("numba", front_numba)):
                labels, split, *parts = front(scan, pose)
                best[name] = np.minimum(best.get(name, np.inf), parts)
                best[name + " labels"] = (labels, split)
        for got, want in zip(best["numba labels"], best["numpy labels"], strict=True):
            np.testing.assert_array_equal(got, want)
        stages["numpy"].append(best["numpy"])
        stages["numba"].append(best["numba"])
    median = {name: np.median(np.array(rows), axis=0) for name, rows in stages.items()}
    print(f"front per scan, 360 beams, {n_obstacles} obstacles, {n_scans} scans [us]")
    print(f"{'backend':>8} {'points':>8} {'cluster':>8} {'split':>8} {'total':>8}")
    for name, row in median.items():
        print(f"{name:>8} " + " ".join(f"{1e6 * v:8.1f}" for v in (*row, row.sum())))
    ratio = median["numpy"] / median["numba"]
    total = median["numpy"].sum() / median["numba"].sum()
    print(f"{'ratio':>8} " + " ".join(f"{v:8.1f}" for v in (*ratio, total)))
    print(f"yardstick np.add(8 floats): {1e6 * yardstick():.2f} us")


def first_call() -> None:
    """Import and first-call time in a fresh process: cold cache, then warm cache."""
    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(root))
        for state in ("empty cache (compiles)", "filled cache (loads)"):
            out = subprocess.run(
                [sys.executable, "-c", FIRST_CALL], env=env, capture_output=True, text=True
            )
            imported, first = (float(v) for v in out.stdout.split())
            print(f"first call, {state}: import {imported:.2f} s, first front {first:.2f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--obstacles", type=int, default=20)
    parser.add_argument("--scans", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-first-call", action="store_true")
    args = parser.parse_args()
    bench(args.obstacles, args.scans, args.repeats)
    if not args.no_first_call:
        first_call()


if __name__ == "__main__":
    main()
