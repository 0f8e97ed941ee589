"""Benchmark: DBSCAN clustering and minimum bounding ellipses per 360-beam scan.

Scenes of 1, 5, 10, 20 and 50 random circles/boxes (the test fixtures' ray caster) seen
from a random pose. Prints medians [us] of

- clustering: ``"fast"`` vs ``"sklearn"`` (ratio = sklearn / fast),
- minimum bounding ellipses of all clusters of the scan: batched cold start, batched warm
  start (from the ellipses of the same obstacles in the previous scan, moved by ~1 cm and
  re-noised), and the textbook Khachiyan iteration one cluster at a time (ratio =
  textbook / batched cold), also per cluster.

Usage: python scripts/benchmark_clustering_ellipse.py [--repeats 30] [--tolerance 5e-3]
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from support.scan_cases import random_scene, ray_cast

from zcbf_gym.perception.clustering import cluster_points
from zcbf_gym.perception.ellipse import minimum_bounding_ellipses

NEIGHBOUR_DISTANCE = 0.15
MIN_POINTS = 3


def median_us(function: Callable[[], object], repeats: int) -> float:
    function()  # warm-up (imports, caches)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return float(np.median(times) * 1e6)


def scans(rng: np.random.Generator, n_obstacles: int, n_scenes: int) -> list[tuple]:
    """(points, next_points) pairs: one scene, then the same obstacles ~1 cm later."""
    pairs = []
    for _ in range(n_scenes):
        pose = (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-np.pi, np.pi))
        scene = random_scene(rng, n_obstacles, pose, ring=(0.4, 3.3))
        points = ray_cast(scene, pose, noise_std=0.01, rng=rng).to_points(pose)
        moved_pose = (pose[0] + 0.01, pose[1], pose[2] + 0.005)
        next_points = ray_cast(scene, moved_pose, noise_std=0.01, rng=rng).to_points(moved_pose)
        pairs.append((points, next_points))
    return pairs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--scenes", type=int, default=5, help="random scenes per row")
    parser.add_argument("--tolerance", type=float, default=5e-3)
    args = parser.parse_args()
    rng = np.random.default_rng(0)

    header = (
        f"{'obst':>4} {'pts':>4} {'clus':>4} | {'fast':>7} {'sklearn':>8} {'ratio':>6} | "
        f"{'cold':>7} {'warm':>7} {'textbk':>8} {'ratio':>6} | {'cold/c':>6} {'warm/c':>6} "
        f"{'txt/c':>7}"
    )
    print("medians [us] per scan (ratio = baseline / fast); last 3 columns per cluster")
    print(header)
    print("-" * len(header))
    for n_obstacles in (1, 5, 10, 20, 50):
        rows: list[list[float]] = []
        for points, next_points in scans(rng, n_obstacles, args.scenes):
            labels = cluster_points(points, NEIGHBOUR_DISTANCE, MIN_POINTS)
            k = int(labels.max()) + 1
            next_labels = cluster_points(next_points, NEIGHBOUR_DISTANCE, MIN_POINTS)
            if k == 0 or int(next_labels.max()) + 1 != k:
                continue  # the move changed the segmentation: no one-to-one warm start
            previous = minimum_bounding_ellipses(points, labels, k, tolerance=args.tolerance)

            def fast(p=next_points) -> object:
                return cluster_points(p, NEIGHBOUR_DISTANCE, MIN_POINTS)

            def reference(p=next_points) -> object:
                return cluster_points(p, NEIGHBOUR_DISTANCE, MIN_POINTS, method="sklearn")

            def cold(p=next_points, lab=next_labels, k=k) -> object:
                return minimum_bounding_ellipses(p, lab, k, tolerance=args.tolerance)

            def warm(p=next_points, lab=next_labels, k=k, prior=previous) -> object:
                return minimum_bounding_ellipses(
                    p, lab, k, tolerance=args.tolerance, warm_start=prior
                )

            def textbook(p=next_points, lab=next_labels, k=k) -> object:
                return minimum_bounding_ellipses(
                    p, lab, k, tolerance=args.tolerance, method="khachiyan", max_iterations=10**5
                )

            rows.append(
                [
                    len(next_points),
                    k,
                    median_us(fast, args.repeats),
                    median_us(reference, args.repeats),
                    median_us(cold, args.repeats),
                    median_us(warm, args.repeats),
                    median_us(textbook, max(3, args.repeats // 10)),
                ]
            )
        if not rows:
            continue
        n_points, k, t_fast, t_ref, t_cold, t_warm, t_text = np.median(np.array(rows), axis=0)
        print(
            f"{n_obstacles:>4} {n_points:>4.0f} {k:>4.0f} | {t_fast:>7.0f} {t_ref:>8.0f} "
            f"{t_ref / t_fast:>6.1f} | {t_cold:>7.0f} {t_warm:>7.0f} {t_text:>8.0f} "
            f"{t_text / t_cold:>6.1f} | {t_cold / k:>6.0f} {t_warm / k:>6.0f} {t_text / k:>7.0f}"
        )


if __name__ == "__main__":
    main()
