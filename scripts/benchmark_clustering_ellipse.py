"""Benchmark: DBSCAN clustering and minimum bounding ellipses per 360-beam scan.

Scenes of 1, 5, 10, 20 and 50 random circles/boxes (the test fixtures' ray caster) seen
from a random pose. Prints medians [us] of

- clustering: ``"fast"`` vs ``"sklearn"`` (ratio = sklearn / fast),
- minimum bounding ellipses of all clusters of the scan, all methods in the same run:
  ``"fast"`` (active-set Newton) and ``"todd-yildirim"``, each cold and warm (from the
  ellipses of the same obstacles in the previous scan, moved by ~1 cm and re-noised), and
  the textbook Khachiyan iteration one cluster at a time; ratios = method / fast cold.

The machine may be shared: compare the columns of one run, not runs.

Usage: python scripts/benchmark_clustering_ellipse.py [--repeats 30] [--tolerance 1e-3]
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
from zcbf_gym.perception.config import PerceptionConfig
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
    parser.add_argument("--tolerance", type=float, default=PerceptionConfig().ellipse_tolerance)
    args = parser.parse_args()
    rng = np.random.default_rng(0)

    header = (
        f"{'obst':>4} {'pts':>4} {'clus':>4} | {'fast':>5} {'sklrn':>6} {'ratio':>5} | "
        f"{'cold':>6} {'warm':>6} {'TYcold':>7} {'TYwarm':>7} {'textbk':>8} | "
        f"{'warm':>5} {'TYcold':>6} {'TYwarm':>6} {'textbk':>7} | {'cold/c':>6}"
    )
    print(
        f"medians [us] per scan, tolerance {args.tolerance:g}; ratios vs fast cold; "
        "last column per cluster"
    )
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

            def clustering(p=next_points, method="fast") -> object:
                return cluster_points(p, NEIGHBOUR_DISTANCE, MIN_POINTS, method=method)

            def ellipses(method, prior=None, p=next_points, lab=next_labels, k=k) -> object:
                return minimum_bounding_ellipses(
                    p,
                    lab,
                    k,
                    tolerance=args.tolerance,
                    warm_start=prior,
                    method=method,
                    max_iterations=10**5,
                )

            textbook_repeats = max(3, args.repeats // 10)
            rows.append(
                [
                    len(next_points),
                    k,
                    median_us(clustering, args.repeats),
                    median_us(lambda: clustering(method="sklearn"), args.repeats),
                    median_us(lambda: ellipses("fast"), args.repeats),
                    median_us(lambda prior=previous: ellipses("fast", prior), args.repeats),
                    median_us(lambda: ellipses("todd-yildirim"), args.repeats),
                    median_us(
                        lambda prior=previous: ellipses("todd-yildirim", prior), args.repeats
                    ),
                    median_us(lambda: ellipses("khachiyan"), textbook_repeats),
                ]
            )
        if not rows:
            continue
        n_points, k, t_fast, t_ref, cold, warm, ty_cold, ty_warm, text = np.median(
            np.array(rows), axis=0
        )
        print(
            f"{n_obstacles:>4} {n_points:>4.0f} {k:>4.0f} | {t_fast:>5.0f} {t_ref:>6.0f} "
            f"{t_ref / t_fast:>5.1f} | {cold:>6.0f} {warm:>6.0f} {ty_cold:>7.0f} {ty_warm:>7.0f} "
            f"{text:>8.0f} | {warm / cold:>5.2f} {ty_cold / cold:>6.1f} {ty_warm / cold:>6.1f} "
            f"{text / cold:>7.0f} | {cold / k:>6.0f}"
        )


if __name__ == "__main__":
    main()
