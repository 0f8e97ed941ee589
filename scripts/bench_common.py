"""Helpers shared by the benchmark and soak scripts: the yardstick, JIT totals, stress scans.

Timings on a shared machine drift by tens of percent between runs, so every script prints,
beside its figures, the time of one ``np.add`` on 8 floats measured in the same run: a
figure is comparable across runs only relative to that yardstick.
"""

from __future__ import annotations

import timeit

import numpy as np

from zcbf_gym.common import LaserScan
from zcbf_gym.common.jit import kernel_stats

RANGE_MIN, RANGE_MAX = 0.12, 3.5


def add8_yardstick(repeats: int = 2000) -> float:
    """Median time [s] of ``np.add`` on two 8-float arrays into a third (per call)."""
    a, b, out = np.ones(8), np.ones(8), np.empty(8)
    times = timeit.repeat(lambda: np.add(a, b, out=out), number=100, repeat=repeats // 100 or 1)
    return float(np.median(times)) / 100


def jit_totals() -> dict[str, int]:
    """Kernels declared so far, kernels compiled or loaded, signatures, cache hits, misses."""
    stats = kernel_stats()
    return {
        "kernels": len(stats),
        "used": sum(1 for s in stats.values() if s["signatures"]),
        "signatures": sum(s["signatures"] for s in stats.values()),
        "cache_hits": sum(s["cache_hits"] for s in stats.values()),
        "cache_misses": sum(s["cache_misses"] for s in stats.values()),
    }


def format_jit_totals(totals: dict[str, int]) -> str:
    return (
        f"{totals['kernels']} kernels declared, {totals['used']} used, "
        f"{totals['signatures']} signatures, {totals['cache_hits']} cache hits, "
        f"{totals['cache_misses']} cache misses (compiled)"
    )


def random_point_scan(rng: np.random.Generator, n_beams: int) -> LaserScan:
    """A full-circle scan of uniformly random ranges in ``[RANGE_MIN, RANGE_MAX]`` [m].

    The worst case for the perception: no structure, so DBSCAN finds many small clusters
    that change every scan and the tracker creates and drops tracks all the time.
    """
    ranges = rng.uniform(RANGE_MIN, RANGE_MAX, n_beams)
    return LaserScan(0.0, 2 * np.pi / n_beams, RANGE_MIN, RANGE_MAX, ranges)


def percentiles_ms(seconds: list[float] | np.ndarray) -> tuple[float, float, float, float]:
    """(median, p95, p99, max) [ms] of per-call times given in seconds."""
    values = 1e3 * np.asarray(seconds, dtype=np.float64)
    if values.size == 0:
        return (float("nan"),) * 4
    median, p95, p99 = np.percentile(values, [50, 95, 99])
    return float(median), float(p95), float(p99), float(values.max())
