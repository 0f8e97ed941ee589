"""Ellipse stage per scan: the compiled kernel against the numpy reference, same run.

Cases: the 20-obstacle, 360-beam scene of ``benchmark_perception.py`` (clusters cut by
the default segmentation, as the pipeline fits them), and the worst case of a 4000-beam
scan of random ranges (hundreds of clusters), with and without the ``max_exact`` cap.
Rows are medians over interleaved repeats; ``np.add`` on 8 floats is printed beside them
as the yardstick of the machine's speed (it is shared). The compile time of the first call
is measured in a fresh process with an empty numba cache, then with the cache filled.

Usage: ``python scripts/benchmark_ellipse_kernel.py [--repeats N]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import timeit
from collections.abc import Callable

import numpy as np
from benchmark_perception import scene_in_view, scene_time

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.perception import PerceptionConfig, clustering, segmentation
from zcbf_gym.perception.ellipse import fallback_counts, fit_ellipses

Case = tuple[np.ndarray, np.ndarray, int]
FIRST_CALL = (
    "import time; import numpy as np; from zcbf_gym.perception.ellipse import fit_ellipses; "
    "t = time.perf_counter(); fit_ellipses(np.array([[0., 0.], [1., 0.], [0., 1.]]), "
    "np.zeros(3, dtype=np.int64), 1); print(time.perf_counter() - t)"
)


def scene_clusters(n_scans: int = 40) -> list[Case]:
    config = PerceptionConfig()
    scene = scene_in_view(20)
    rng = np.random.default_rng(20)
    cases = []
    for t in scene_time(np.arange(n_scans) * scene.scan_period):
        scan = scene.raycast(t, rng)[0]
        pose = scene.robot_pose(t)
        points = scan.to_points(pose)
        labels = clustering.cluster_points(points, config.neighbour_distance, config.min_points)
        bearings = segmentation.beam_bearings(scan.angles[scan.valid_mask()], pose[2])
        labels, k = segmentation.split_clusters(
            points, labels, bearings, config.max_segment_length, config.neighbour_distance
        )
        cases.append((points, labels, k))
    return cases


def random_scan_clusters(beams: int = 4000, n_scans: int = 3) -> list[Case]:
    rng = np.random.default_rng(4000)
    cases = []
    for _ in range(n_scans):
        angles = np.linspace(-np.pi, np.pi, beams, endpoint=False)
        scan = LaserScan(
            ranges=rng.uniform(0.2, 5.0, beams),
            angle_min=-np.pi,
            angle_increment=float(angles[1] - angles[0]),
            range_min=0.1,
            range_max=6.0,
        )
        points = scan.to_points(np.zeros(3))
        labels = clustering.cluster_points(points, 0.15, 3)
        cases.append((points, labels, int(labels.max()) + 1))
    return cases


def per_scan(cases: list[Case], **options) -> Callable[[], None]:
    def run() -> None:
        for points, labels, k in cases:
            fit_ellipses(points, labels, k, **options)

    return run


def compare(name: str, cases: list[Case], repeats: int, **options) -> None:
    """Median time per scan of both backends and the yardstick, interleaved."""
    x = np.ones(8)
    runs = {b: per_scan(cases, backend=b, **options) for b in ("numba", "numpy")}
    times: dict[str, list[float]] = {"numba": [], "numpy": [], "add": []}
    runs["numba"]()  # compile (or load from the cache) before timing
    for _ in range(repeats):
        for backend, run in runs.items():
            times[backend].append(timeit.timeit(run, number=1) / len(cases))
        times["add"].append(timeit.timeit(lambda: np.add(x, x), number=10000) / 10000)
    m = {key: float(np.median(value)) for key, value in times.items()}
    status = [fit_ellipses(p, lab, k, **options)[1] for p, lab, k in cases]
    counts = fallback_counts(np.concatenate(status))
    clusters = np.mean([k for _, _, k in cases])
    print(
        f"{name}: {clusters:.0f} clusters/scan, numba {1e6 * m['numba']:.1f} us, numpy "
        f"{1e6 * m['numpy']:.1f} us per scan, ratio {m['numpy'] / m['numba']:.1f}; "
        f"np.add(8) {1e9 * m['add']:.0f} ns; fallbacks over all scans {counts}"
    )


def first_call_seconds(cache_dir: str) -> float:
    environment = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    output = subprocess.run(
        [sys.executable, "-c", FIRST_CALL], env=environment, capture_output=True, text=True
    )
    return float(output.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as cache_dir:
        cold = first_call_seconds(cache_dir)
        warm = first_call_seconds(cache_dir)
    print(f"first call: {cold:.2f} s compiling (empty cache), {warm:.2f} s from the cache")
    config = PerceptionConfig()
    options = {
        "tolerance": config.ellipse_tolerance,
        "min_semi_axis": config.min_semi_axis,
        "max_iterations": config.ellipse_max_iterations,
    }
    compare("20 obstacles, 360 beams", scene_clusters(), args.repeats, **options)
    worst = random_scan_clusters()
    compare("4000 random beams, max_exact=64", worst, 5, max_exact=64, **options)
    compare("4000 random beams, no cap", worst, 5, **options)


if __name__ == "__main__":
    main()
