"""The compiled cluster splitting gives the numpy reference's chunks exactly."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support.scan_cases import Box, random_scene, ray_cast

from zcbf_gym.perception.clustering import cluster_points
from zcbf_gym.perception.config import BACKENDS
from zcbf_gym.perception.kernels.segmentation import _bearing_order, split_labels
from zcbf_gym.perception.segmentation import SEGMENTATION_BACKENDS, beam_bearings, split_clusters

GAP = 0.15


def both(points, labels, bearings, max_length, max_gap=GAP) -> tuple[np.ndarray, int]:
    """The numba chunks, after checking them against the numpy reference's."""
    numba, n_numba = split_clusters(points, labels, bearings, max_length, max_gap, "numba")
    numpy, n_numpy = split_clusters(points, labels, bearings, max_length, max_gap, "numpy")
    np.testing.assert_array_equal(numba, numpy)
    assert n_numba == n_numpy and isinstance(n_numba, int)
    assert numba.dtype == np.int64
    return numba, n_numba


def test_backends_listed_as_in_the_config() -> None:
    assert SEGMENTATION_BACKENDS == BACKENDS


def room(pose: np.ndarray, n_beams: int, rng: np.random.Generator) -> tuple:
    """A square room (one ring cluster) with obstacles inside: points, labels, bearings."""
    walls = [Box((0.0, 1.5), (1.6, 0.05), 0.0), Box((0.0, -1.5), (1.6, 0.05), 0.0)]
    walls += [Box((1.5, 0.0), (0.05, 1.6), 0.0), Box((-1.5, 0.0), (0.05, 1.6), 0.0)]
    obstacles = walls + random_scene(rng, 4, tuple(pose), ring=(0.4, 1.0))
    scan = ray_cast(obstacles, tuple(pose), n_beams=n_beams, noise_std=0.01, rng=rng)
    points = scan.to_points(pose)
    bearings = beam_bearings(scan.angles[scan.valid_mask()], pose[2])
    return points, cluster_points(points, GAP, 3), bearings


@pytest.mark.parametrize("n_beams", [3, 60, 360, 1440, 4000])
@pytest.mark.parametrize("max_length", [0.3, 1.0, 2.5, 100.0])
def test_equals_numpy_on_scans_with_walls_and_obstacles(n_beams, max_length) -> None:
    rng = np.random.default_rng(n_beams)
    for _ in range(3):
        pose = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-4, 4)])
        both(*room(pose, n_beams, rng), max_length)
        scan = ray_cast(random_scene(rng, 20, tuple(pose)), tuple(pose), n_beams=n_beams)
        points = scan.to_points(pose)
        bearings = beam_bearings(scan.angles[scan.valid_mask()], pose[2])
        both(points, cluster_points(points, GAP, 3), bearings, max_length)


def test_ring_is_cut_and_obstacles_kept() -> None:
    pose = np.array([0.2, -0.3, 1.0])
    points, labels, bearings = room(pose, 720, np.random.default_rng(0))
    split, n = both(points, labels, bearings, 1.0)
    assert n >= labels.max() + 1 + 5  # the walls, partly hidden, in chunks of at most 1 m
    np.testing.assert_array_equal(split < 0, labels < 0)


def test_disabled_empty_and_all_noise() -> None:
    points = np.random.default_rng(1).uniform(0, 1, (5, 2))
    labels = np.array([0, 0, 1, -1, 1])
    for disabled in (None, 0.0):
        split, n = both(points, labels, np.linspace(0, 1, 5), disabled)
        np.testing.assert_array_equal(split, labels)
        assert n == 2
    both(np.empty((0, 2)), np.empty(0, dtype=np.int64), np.empty(0), 1.0)
    split, n = both(points, np.full(5, -1), np.linspace(0, 1, 5), 1.0)
    assert n == 0 and np.all(split == -1)


def test_kernel_counts_clusters_itself() -> None:
    points = np.array([[0.0, 0.0], [0.1, 0.0], [3.0, 0.0]])
    labels, n = split_labels(points, np.array([-1, -1, -1]), np.zeros(3), 1.0, GAP)
    assert n == 0 and labels.tolist() == [-1, -1, -1]
    labels, n = split_labels(points, np.array([1, 1, 0]), np.array([0.1, 0.2, 0.3]), 1.0, GAP)
    assert n == 2 and labels.tolist() == [1, 1, 0]


def test_mismatched_lengths_are_rejected_before_the_kernel() -> None:
    with pytest.raises(ValueError, match="split_clusters needs"):
        split_clusters(np.zeros((4, 2)), np.zeros(3, dtype=int), np.zeros(4), 1.0, GAP)
    with pytest.raises(ValueError, match="split_clusters needs"):
        split_clusters(np.zeros((3, 2)), np.zeros(3, dtype=int), np.zeros(4), 1.0, GAP)
    with pytest.raises(ValueError, match="backend"):
        split_clusters(np.zeros((3, 2)), np.zeros(3, dtype=int), np.zeros(3), 1.0, GAP, "c")


@pytest.mark.parametrize(
    "bearings",
    [
        [0.0, 0.1, 0.2, 0.3],  # sorted
        [2.0, 3.0, 0.5, 1.0],  # one rotation
        [2.0, 2.0, 0.5, 2.0],  # a tie across the cut: not in index order, so sorted
        [1.0, 1.0, 1.0, 1.0],
        [3.0, 2.0, 1.0, 0.0],  # clockwise scanner
        [0.5, 0.1, 0.9, 0.2],
        [0.5, np.nan, 0.1, 0.2],
        [np.nan, 0.3, 0.1, 0.2],
    ],
)
def test_bearing_order_is_a_stable_sort(bearings) -> None:
    bearings = np.array(bearings)
    np.testing.assert_array_equal(_bearing_order(bearings), np.argsort(bearings, kind="stable"))


@settings(max_examples=150, deadline=None)
@given(
    n=st.integers(1, 80),
    n_labels=st.integers(1, 6),
    step=st.sampled_from([0.02, 0.1, 0.3]),
    cyclic=st.booleans(),
    max_length=st.sampled_from([0.05, 0.25, 1.0]),
    seed=st.integers(0, 2**16),
)
def test_equals_numpy_on_random_chains(n, n_labels, step, cyclic, max_length, seed) -> None:
    # A random walk with labels at random (noise included), bearings either a rotated
    # scan order (the fast path) or a few repeated values in random order (ties, sorting).
    rng = np.random.default_rng(seed)
    points = np.cumsum(rng.normal(scale=step, size=(n, 2)), axis=0)
    labels = rng.integers(-1, n_labels, n)
    if cyclic:
        bearings = np.roll(np.sort(rng.uniform(0, 2 * np.pi, n)), int(rng.integers(n)))
    else:
        bearings = rng.integers(0, 5, n) * 0.5
    both(points, labels, bearings, max_length)


def test_equals_numpy_on_recorded_scans(real_scans) -> None:
    n_chunks = 0
    for k, scan in enumerate(real_scans[::4]):
        pose = np.array([0.3, -0.2, 0.05 * k])
        points = scan.to_points(pose)
        bearings = beam_bearings(scan.angles[scan.valid_mask()], pose[2])
        n_chunks += both(points, cluster_points(points, GAP, 3), bearings, 1.0)[1]
    assert n_chunks > len(real_scans) // 4
