"""Hypothesis strategies for the fuzz suite: scans, poses, times, actions, configs, files.

Large scans (up to 4,000 beams) are built with numpy from a drawn seed and a drawn kind
(the pathology), not element by element: hypothesis would spend its whole budget drawing
floats. Short scans are drawn element by element, so every special float (NaN, +-inf,
-0.0, subnormals, 1e308) appears in every position and shrinks to a minimal example.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from hypothesis import strategies as st

from zcbf_gym.common.laser_scan import LaserScan

SPECIAL_RANGES = (math.nan, math.inf, -math.inf, -1.0, -0.0, 0.0, 1e-300, 1e308, 1e6)
"""Readings a driver may report: dropouts, out-of-range markers, garbage, overflows."""

SCAN_KINDS = ("clutter", "blobs", "all_invalid", "constant", "mixed")


@dataclass(frozen=True)
class ScanStep:
    """One control step's inputs: scan, robot pose and time stamp."""

    scan: LaserScan
    pose: np.ndarray
    time: float


def _ranges_from_seed(kind: str, n: int, seed: int, range_max: float) -> np.ndarray:
    """``n`` ranges of a given pathology, reproducible from ``seed``."""
    rng = np.random.default_rng(seed)
    if kind == "clutter":  # random points everywhere: up to n/3 clusters
        ranges = rng.uniform(0.0, 1.2 * range_max, n)
    elif kind == "blobs":  # a few arcs of constant range with noise: obstacles
        ranges = np.full(n, math.inf)
        for _ in range(int(rng.integers(1, 8))):
            start, width = int(rng.integers(0, n)), int(rng.integers(1, max(2, n // 4)))
            ranges[start : start + width] = rng.uniform(0.0, range_max) + rng.normal(
                0.0, 0.01, len(ranges[start : start + width])
            )
    elif kind == "all_invalid":
        ranges = rng.choice(np.array([math.nan, math.inf, -math.inf, -1.0, 2e308 / 2]), n)
    elif kind == "constant":  # a circular wall around the sensor
        ranges = np.full(n, rng.uniform(0.0, range_max))
    else:  # mixed: clutter with a fraction of special readings
        ranges = rng.uniform(0.0, range_max, n)
        bad = rng.random(n) < rng.uniform(0.0, 1.0)
        ranges[bad] = rng.choice(np.array(SPECIAL_RANGES), int(bad.sum()))
    return ranges


@st.composite
def ranges_arrays(draw: st.DrawFn, range_max: float = 3.5, max_beams: int = 4000) -> np.ndarray:
    """1..``max_beams`` ranges with every pathology (NaN, +-inf, negative, zero, huge)."""
    if draw(st.booleans()):
        values = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from(SPECIAL_RANGES)
        values = values | st.floats(0.0, range_max)
        return np.array(draw(st.lists(values, min_size=1, max_size=min(64, max_beams))))
    n = draw(st.sampled_from((1, 2, 3, 360, max_beams)) | st.integers(1, max_beams))
    kind = draw(st.sampled_from(SCAN_KINDS))
    return _ranges_from_seed(kind, n, draw(st.integers(0, 2**32 - 1)), range_max)


@st.composite
def angle_increments(draw: st.DrawFn, n_beams: int) -> float:
    """Full-circle, tiny and huge increments, clockwise (negative) or not."""
    size = draw(
        st.sampled_from((2.0 * math.pi / n_beams, 1e-9, math.radians(1.0), 10.0))
        | st.floats(1e-12, 100.0)
    )
    return -size if draw(st.booleans()) else size


@st.composite
def scans(draw: st.DrawFn, max_beams: int = 4000) -> LaserScan:
    """A valid LaserScan whose readings and layout are anything a driver might send."""
    range_min = draw(st.sampled_from((0.0, 0.12)) | st.floats(0.0, 1.0))
    range_max = range_min + draw(st.sampled_from((3.5, 1e-6, 1e3)) | st.floats(1e-3, 100.0))
    ranges = draw(ranges_arrays(range_max=range_max, max_beams=max_beams))
    return LaserScan(
        angle_min=draw(st.sampled_from((0.0, -math.pi)) | st.floats(-10.0, 10.0)),
        angle_increment=draw(angle_increments(len(ranges))),
        range_min=range_min,
        range_max=range_max,
        ranges=ranges,
    )


def poses(max_coordinate: float = 1e6) -> st.SearchStrategy[np.ndarray]:
    """Poses up to ``max_coordinate`` [m] from the origin, any heading (also |theta| >> pi)."""
    coordinate = st.sampled_from((0.0, max_coordinate, -max_coordinate)) | st.floats(
        -max_coordinate, max_coordinate
    )
    heading = st.floats(-1e3, 1e3) | st.sampled_from((0.0, math.pi, -math.pi, 1e6))
    return st.tuples(coordinate, coordinate, heading).map(np.array)


@st.composite
def time_sequences(draw: st.DrawFn, n: int) -> list[float]:
    """``n`` non-decreasing stamps: equal, tiny and huge steps, ROS-like offsets."""
    start = draw(st.sampled_from((0.0, 1.7e9, 1e-300)) | st.floats(0.0, 1e9))
    steps = st.sampled_from((0.0, 1e-9, 0.1, 1e3, 1e6)) | st.floats(0.0, 10.0)
    times = [start]
    for _ in range(n - 1):
        times.append(times[-1] + draw(steps))
    return times


@st.composite
def scan_sequences(draw: st.DrawFn, max_steps: int = 4, max_beams: int = 4000) -> list[ScanStep]:
    """1..``max_steps`` steps; sometimes the same scan and pose repeated (a frozen driver)."""
    n = draw(st.integers(1, max_steps))
    times = draw(time_sequences(n))
    if draw(st.booleans()):
        scan, pose = draw(scans(max_beams)), draw(poses())
        return [ScanStep(scan, pose, t) for t in times]
    # A moving robot: the poses drift from one far point, as in a long run.
    origin = draw(poses())
    steps = []
    for t in times:
        offset = np.array(draw(st.tuples(*(st.floats(-1.0, 1.0),) * 3)))
        steps.append(ScanStep(draw(scans(max_beams)), origin + offset, t))
    return steps


# -------------------------------------------------------------- bad API arguments
ANY_VALUE = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.complex_numbers(),
    st.text(max_size=8),
    st.binary(max_size=8),
    st.lists(st.floats(allow_nan=True), max_size=4),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
    st.sampled_from(
        (np.float32(0.5), np.int64(3), np.bool_(True), np.array([1.0, 2.0]), 10**400, -(10**400))
    ),
)
"""Values of every kind, for arguments that should refuse most of them by name."""


def actions() -> st.SearchStrategy[object]:
    """Valid numbers, strings, bools, complex, object arrays, NaN, wrong shapes."""
    real = st.floats(allow_nan=True, allow_infinity=True) | st.integers(-(2**1100), 2**1100)
    element = real | ANY_VALUE
    return st.one_of(
        st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)).map(np.array),
        st.lists(element, min_size=0, max_size=3),
        st.tuples(element, element),
        st.lists(real, min_size=2, max_size=2).map(lambda v: np.array(v, dtype=object)),
        st.lists(st.complex_numbers(), min_size=2, max_size=2).map(np.array),
        st.lists(st.text(max_size=3), min_size=2, max_size=2).map(np.array),
        st.sampled_from(
            (
                np.zeros((2, 1)),
                np.zeros((1, 2)),
                np.zeros(0),
                np.array([True, False]),
                np.array([0.1, 0.2], dtype=np.float16),
                np.array([1, 2], dtype=np.uint8),
                np.float64(0.3),
            )
        ),
        ANY_VALUE,
    )


def field_values(default: object) -> st.SearchStrategy[object]:
    """Values for a config field: near its default (in and out of range) or anything."""
    if isinstance(default, bool):
        near: st.SearchStrategy[object] = st.booleans()
    elif isinstance(default, int):
        near = st.integers(-3, 2 * default + 3) | st.sampled_from((0, -1, 10**6))
    elif isinstance(default, float):
        near = st.floats(allow_nan=True, allow_infinity=True) | st.floats(
            -2 * abs(default) - 1, 2 * abs(default) + 1
        )
    elif isinstance(default, str):
        near = st.sampled_from(("numba", "numpy", "fast", "sklearn", "khachiyan", "radial"))
    else:
        near = st.nothing()
    return near | ANY_VALUE
