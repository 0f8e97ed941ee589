"""Time of ``ReferenceScans.measure`` + ``remember`` per scan: numba against numpy.

The scene of ``benchmark_perception.py`` (``n`` circles in view, a third of them moving,
360 beams); one LocalPerception per variant, all fed the same scans interleaved (the order
alternating every scan), so that the machine's load hits them alike. Variants: the numpy
reference and the compiled backend with each grid cell size given. Medians over the scans
after the first 10; the yardstick is ``np.add`` on 8 floats (best of 5 x 2000).

``--random-points`` times instead the worst case: 360 beams of random ranges drifting a
few millimetres a scan, every point its own cluster and track (``min_points=1``), and
prints the median ``time_registration`` of each backend.

Usage: ``python scripts/benchmark_registration.py [--obstacles N] [--scans N]
[--cells 0.25 0.5 ...] [--random-points] [--bag]``; ``--bag`` times the recorded bag's
first ``--scans`` scans instead of the scene.
"""

from __future__ import annotations

import argparse
import itertools
import time
import timeit
from collections.abc import Callable

import numpy as np
from benchmark_perception import BAG, scene_in_view, scene_time

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.perception import LocalPerception, PerceptionConfig, read_laser_scans
from zcbf_gym.perception.kernels.surfaces import CELL_SIZE


def _timed(perception: LocalPerception, sink: dict[str, list[float]]) -> None:
    """Record the wall-clock time of every measure and remember call into ``sink``."""
    references = perception._tracks.references
    for name in ("measure", "remember"):
        original = getattr(references, name)

        def wrapper(*args: object, _call: Callable = original, _name: str = name) -> object:
            start = time.perf_counter()
            out = _call(*args)
            sink[_name].append(time.perf_counter() - start)
            return out

        setattr(references, name, wrapper)


def random_points(n_scans: int) -> None:
    """Median ``time_registration`` of both backends on drifting random points."""
    rng = np.random.default_rng(5)
    ranges = rng.uniform(0.3, 3.4, size=360)
    scans = []
    for _ in range(n_scans):
        ranges = np.clip(ranges + rng.normal(0.0, 0.004, size=360), 0.2, 3.45)
        scans.append(LaserScan(-np.pi, 2 * np.pi / 360, 0.12, 3.5, ranges))
    for backend in ("numpy", "numba"):
        config = PerceptionConfig(backend=backend, min_points=1, neighbour_distance=0.01)
        perception = LocalPerception(config)
        seconds = []
        for k, scan in enumerate(scans):
            result = perception.update(scan, np.zeros(3), 0.1 * k)
            seconds.append(result.diagnostics["time_registration"])
        print(
            f"random points, {backend}: {result.num_tracks} tracks, time_registration "
            f"{1e3 * np.median(seconds[10:]):.2f} ms (median of {n_scans - 10} scans)"
        )


def compare(label: str, stamped: list, cells: list[float]) -> None:
    """Time measure + remember of numpy and numba (each cell size) on ``(time, scan,
    pose)`` scans, interleaved, and print the medians."""
    variants = {"numpy": LocalPerception(PerceptionConfig(backend="numpy"))}
    for cell in cells:
        perception = LocalPerception(PerceptionConfig(backend="numba"))
        perception._tracks.references.cell_size = cell
        variants[f"numba, cell {cell:g} m"] = perception
    sinks = {name: {"measure": [], "remember": []} for name in variants}
    for name, perception in variants.items():
        _timed(perception, sinks[name])
    start = time.perf_counter()
    names = list(variants)
    for k, (stamp, scan, pose) in enumerate(stamped):
        for name in names if k % 2 else names[::-1]:
            result = variants[name].update(scan, pose, stamp)
        if k == 0:
            first = time.perf_counter() - start
    a, out = np.ones(8), np.empty(8)
    yardstick = min(timeit.repeat(lambda: np.add(a, a, out=out), number=2000, repeat=5)) / 2000
    print(
        f"{label}, {len(stamped)} scans, {result.num_tracks} tracks at the end; first scan "
        f"of all variants {first:.2f} s (numba compile or cache load); yardstick np.add on "
        f"8 floats {1e6 * yardstick:.2f} us"
    )
    reference = None
    for name in names:
        measure = np.array(sinks[name]["measure"][10:])
        remember = np.array(sinks[name]["remember"][10:])
        total = float(np.median(measure + remember))
        reference = reference or total
        print(
            f"{name:18s} measure {1e6 * np.median(measure):7.1f} us, remember "
            f"{1e6 * np.median(remember):5.1f} us, both {1e6 * total:7.1f} us "
            f"= {total / yardstick:5.0f} np.add; numpy / this {reference / total:5.1f}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--obstacles", type=int, default=20)
    parser.add_argument("--scans", type=int, default=300)
    parser.add_argument("--cells", type=float, nargs="*", default=[CELL_SIZE])
    parser.add_argument("--random-points", action="store_true")
    parser.add_argument("--bag", action="store_true", help="the recorded bag's first scans")
    args = parser.parse_args()
    if args.random_points:
        random_points(args.scans)
        return
    if args.bag:
        scans = itertools.islice(read_laser_scans(BAG), args.scans)
        compare("recorded bag (512 beams)", [(t, s, np.zeros(3)) for t, s in scans], args.cells)
        return
    scene = scene_in_view(args.obstacles)
    rng = np.random.default_rng(args.obstacles)
    times = scene_time(np.arange(args.scans) * scene.scan_period)
    stamped = [
        (0.1 * k, scene.raycast(t, rng)[0], scene.robot_pose(t)) for k, t in enumerate(times)
    ]
    compare(f"{args.obstacles} obstacles", stamped, args.cells)


if __name__ == "__main__":
    main()
