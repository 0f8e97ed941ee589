"""Soak run of the safety filter and the perception: memory and time per call stay bounded.

Part 1 feeds ``SafetyFilter.filter`` a long mix of scans: a normal scene (a field of 20
static discs, the robot scripted back and forth as in ``benchmark_filter.py``) and, with
probability ``--random-share`` per step, a scan of uniformly random ranges (the worst case:
many clusters that change every scan, tracks created and dropped all the time). Part 2
feeds ``LocalPerception.update`` random-point scans only. Every ``--every`` calls it prints
the resident set size (``/proc/self/statm``, Linux), the median / p99 / max wall time per
call over the window, the median / p99 / max process CPU time (free of the waits for a core
on a loaded machine) and the track count; at the end, the least-squares slope of RSS and of
the median CPU time over calls (the first row is left out: it holds imports, allocations and
compilation). A leak shows as a positive RSS slope that does not flatten; unbounded state
(tracks that are never dropped) as a growing time slope.

    python scripts/soak_filter.py [--steps 1000000] [--perception-scans 100000]
        [--every 10000] [--random-share 0.1] [--method cbf-zone] [--backend numba]
        [--plugin MODULE]

This is not a test: the default run takes hours on a shared machine; use small counts to
try it (``--steps 20000 --perception-scans 5000 --every 1000``).
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from time import perf_counter, process_time

import numpy as np
from bench_common import add8_yardstick, format_jit_totals, jit_totals, random_point_scan
from benchmark_filter import DT, ROBOT, U_NOMINAL, disc_field, scan_of, scripted_pose

from zcbf_gym.common import LaserScan
from zcbf_gym.control import FilterConfig, SafetyFilter
from zcbf_gym.control.methods import filter_method_names
from zcbf_gym.perception import LocalPerception, PerceptionConfig
from zcbf_gym.plugins import load_plugins

PAGE_SIZE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096


def rss_mb() -> float:
    """Resident set size of this process [MB] (second field of ``/proc/self/statm``)."""
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * PAGE_SIZE / 2**20


def soak(label: str, calls: int, every: int, call: Callable[[int], int]) -> None:
    """Run ``call(k) -> n_tracks`` ``calls`` times; print a row every ``every`` calls."""
    print(f"\n## {label}: {calls} calls, a row every {every}")
    print(f"yardstick np.add on 8 floats: {1e6 * add8_yardstick():.2f} us")
    print(f"{'calls':>9} {'RSS MB':>8} {'median ms':>9} {'p99 ms':>8} {'max ms':>8} "
          f"{'cpu med ms':>10} {'cpu p99':>8} {'cpu max':>8} {'tracks':>6} "
          f"{'tracks max':>10}")  # fmt: skip
    rows, window, cpu_window, tracks_max = [], np.empty(every), np.empty(every), 0
    for k in range(calls):
        start, cpu_start = perf_counter(), process_time()
        n_tracks = call(k)
        window[k % every] = perf_counter() - start
        cpu_window[k % every] = process_time() - cpu_start
        tracks_max = max(tracks_max, n_tracks)
        if (k + 1) % every == 0 or k + 1 == calls:
            times = 1e3 * window[: (k % every) + 1]
            cpu_times = 1e3 * cpu_window[: (k % every) + 1]
            cpu, cpu_p99 = np.percentile(cpu_times, [50, 99])
            median, p99 = np.percentile(times, [50, 99])
            rows.append((k + 1, rss_mb(), cpu))
            print(f"{k + 1:9d} {rows[-1][1]:8.1f} {median:9.3f} {p99:8.3f} {times.max():8.3f} "
                  f"{cpu:10.3f} {cpu_p99:8.3f} {cpu_times.max():8.3f} {n_tracks:6d} "
                  f"{tracks_max:10d}")  # fmt: skip
    if len(rows) >= 3:
        calls_done, rss, median = (np.array(column) for column in zip(*rows[1:], strict=True))
        rss_slope = np.polyfit(calls_done, rss, 1)[0]
        time_slope = np.polyfit(calls_done, median, 1)[0]
        print(f"slope (rows after the first): RSS {1e5 * rss_slope:+.3f} MB per 100k calls, "
              f"median CPU time {1e5 * time_slope:+.4f} ms per 100k calls")  # fmt: skip
    else:
        print("slope: needs at least 3 rows (raise the call count or lower --every)")


def filter_soak(args: argparse.Namespace) -> None:
    config = FilterConfig(perception=PerceptionConfig(backend=args.backend))
    safety = SafetyFilter(ROBOT, config, args.method)
    discs, goal = disc_field(20, args.seed), np.array([4.0, 0.0])
    rng = np.random.default_rng(args.seed)

    def step(k: int) -> int:
        pose = scripted_pose(k)
        scan: LaserScan
        if rng.uniform() < args.random_share:
            scan = random_point_scan(rng, 360)
        else:
            scan = scan_of(discs, pose)
        _, diagnostics = safety.filter(U_NOMINAL, scan, pose, k * DT, goal=goal)
        return diagnostics.n_tracks

    label = (f"SafetyFilter.filter ({args.method}, backend {args.backend}), "
             f"{args.random_share:.0%} random-point scans")  # fmt: skip
    soak(label, args.steps, args.every, step)


def perception_soak(args: argparse.Namespace) -> None:
    perception = LocalPerception(PerceptionConfig(backend=args.backend))
    rng, origin = np.random.default_rng(args.seed + 1), np.zeros(3)

    def update(k: int) -> int:
        return perception.update(random_point_scan(rng, 360), origin, k * DT).num_tracks

    label = f"LocalPerception.update on random-point scans (360 beams, backend {args.backend})"
    soak(label, args.perception_scans, args.every, update)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1_000_000, help="filter calls")
    parser.add_argument("--perception-scans", type=int, default=100_000)
    parser.add_argument("--every", type=int, default=10_000, help="calls per table row")
    parser.add_argument("--random-share", type=float, default=0.1)
    parser.add_argument("--method", default="cbf-zone", help="a registered filter method")
    parser.add_argument("--backend", choices=("numba", "numpy"), default="numba")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--plugin", action="append", default=[], metavar="MODULE",
                        help="import a module that registers filter methods first")  # fmt: skip
    args = parser.parse_args()
    load_plugins(args.plugin)
    if args.method not in filter_method_names():
        parser.error(f"--method must be one of {', '.join(filter_method_names())}")
    if args.every < 1 or args.steps < 0 or args.perception_scans < 0:
        parser.error("--every must be >= 1 and the call counts >= 0")
    if not 0.0 <= args.random_share <= 1.0:
        parser.error("--random-share must be in [0, 1]")
    if args.steps:
        filter_soak(args)
    if args.perception_scans:
        perception_soak(args)
    print(f"\nthis process: {format_jit_totals(jit_totals())}")


if __name__ == "__main__":
    main()
