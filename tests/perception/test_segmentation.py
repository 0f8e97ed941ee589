"""Splitting long clusters (walls) into chunks of bounded path length."""

from __future__ import annotations

import numpy as np
import pytest
from support.scan_cases import Box, Circle, ray_cast

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.perception import LocalPerception, PerceptionConfig
from zcbf_gym.perception.clustering import cluster_points
from zcbf_gym.perception.ellipse import ellipse_values
from zcbf_gym.perception.segmentation import beam_bearings, split_clusters

GAP = 0.15


def _corner_walls(length: float = 3.0, thickness: float = 0.05) -> list[Box]:
    """Two walls meeting at the origin: along +x and along +y (an L seen from inside)."""
    return [
        Box(center=(length / 2, -thickness), half_extents=(length / 2, thickness), angle=0.0),
        Box(center=(-thickness, length / 2), half_extents=(thickness, length / 2), angle=0.0),
    ]


def _split(scan: LaserScan, pose: np.ndarray, max_length: float | None) -> tuple:
    points = scan.to_points(pose)
    labels = cluster_points(points, GAP, 3)
    bearings = beam_bearings(scan.angles[scan.valid_mask()], pose[2])
    return points, labels, *split_clusters(points, labels, bearings, max_length, GAP)


def _path_lengths(points: np.ndarray, labels: np.ndarray, bearings: np.ndarray) -> np.ndarray:
    """Path length of each chunk in cyclic bearing order (opened at its largest step)."""
    lengths = []
    for label in range(labels.max() + 1):
        member = points[labels == label][np.argsort(bearings[labels == label])]
        steps = np.hypot(*(np.roll(member, -1, axis=0) - member).T)
        lengths.append(steps.sum() - steps.max() if len(member) > 1 else 0.0)
    return np.array(lengths)


def test_l_shaped_wall_no_longer_yields_an_ellipse_containing_the_robot() -> None:
    pose = np.array([1.0, 1.0, 0.3])
    scan = ray_cast(_corner_walls(), pose=tuple(pose))
    whole = LocalPerception(PerceptionConfig(max_segment_length=None)).update(scan, pose, 0.0)
    assert whole.diagnostics["n_clusters"] == 1
    # The premise: the one L-shaped cluster's ellipse covers the robot.
    assert ellipse_values(whole.ellipses, pose[None, None, :2])[0, 0] < 1.0
    split = LocalPerception().update(scan, pose, 0.0)
    assert split.diagnostics["n_dbscan_clusters"] == 1
    assert split.diagnostics["n_clusters"] >= 5  # ~5.4 m of visible wall
    values = ellipse_values(split.ellipses, np.broadcast_to(pose[:2], (split.num_tracks, 1, 2)))
    # Outside every chunk's ellipse, with room for the robot's footprint (0.105 m).
    assert values.min() > 1.0
    distance = np.hypot(*(split.centers - pose[:2]).T) - split.semi_axes[:, 0]
    assert np.all(distance > 0.105)


def test_chunks_partition_each_cluster_with_bounded_balanced_path_length() -> None:
    pose = np.array([1.0, 1.0, -2.0])
    obstacles = [*_corner_walls(), Circle(center=(2.0, 2.0), radius=0.2)]
    scan = ray_cast(obstacles, pose=tuple(pose), noise_std=0.01)
    points, labels, split, n = _split(scan, pose, 1.0)
    bearings = beam_bearings(scan.angles[scan.valid_mask()], pose[2])
    # No point lost, noise stays noise, labels contiguous, each chunk inside one cluster.
    np.testing.assert_array_equal(split < 0, labels < 0)
    assert set(np.unique(split[split >= 0])) == set(range(n))
    for chunk in range(n):
        assert np.unique(labels[split == chunk]).shape[0] == 1
    lengths = _path_lengths(points, split, bearings)
    assert lengths.max() <= 1.0 + 1e-9
    chunk_cluster = np.array([labels[split == chunk][0] for chunk in range(n)])
    wall = np.bincount(labels[labels >= 0]).argmax()
    wall_chunks = lengths[chunk_cluster == wall]
    # Balanced: the wall's chunks are about equally long (no sliver at the end).
    assert wall_chunks.shape[0] >= 5 and wall_chunks.min() >= 0.5
    assert wall_chunks.max() - wall_chunks.min() < 0.1
    # The circle (a visible arc of ~0.5 m) is one chunk of its own.
    assert np.sum(chunk_cluster != wall) == 1


def test_small_obstacle_cluster_is_untouched() -> None:
    pose = np.array([0.0, 0.0, 0.0])
    obstacles = [Circle(center=(1.5, 0.5), radius=0.3), Box((-1.0, 1.0), (0.3, 0.2), 0.4)]
    scan = ray_cast(obstacles, pose=tuple(pose), noise_std=0.01)
    _, labels, split, n = _split(scan, pose, 1.0)
    assert n == labels.max() + 1 == 2
    np.testing.assert_array_equal(split, labels)


@pytest.mark.parametrize("center", [(-1.5, 0.0), (1.5, 0.0)])
def test_cluster_straddling_the_scan_seam_stays_whole(center: tuple[float, float]) -> None:
    # Beam 0 points at -pi (sensor seam, behind) and bearing 0 is the world +x axis.
    pose = np.zeros(3)
    scan = ray_cast([Circle(center=center, radius=0.4)], pose=tuple(pose))
    _, labels, split, n = _split(scan, pose, 1.0)
    assert labels.max() == 0 and n == 1 and np.all(split == 0)


def test_closed_ring_is_cut_into_chunks() -> None:
    # The robot inside a square room 3 m across: every wall in range, one ring cluster.
    walls = [
        Box((0.0, 1.5), (1.6, 0.05), 0.0),
        Box((0.0, -1.5), (1.6, 0.05), 0.0),
        Box((1.5, 0.0), (0.05, 1.6), 0.0),
        Box((-1.5, 0.0), (0.05, 1.6), 0.0),
    ]
    pose = np.array([0.2, -0.3, 1.0])
    scan = ray_cast(walls, pose=tuple(pose), n_beams=720)
    points, labels, split, n = _split(scan, pose, 1.0)
    assert labels.max() == 0 and np.all(labels == 0)
    bearings = beam_bearings(scan.angles[scan.valid_mask()], pose[2])
    lengths = _path_lengths(points, split, bearings)
    assert n == 12 and lengths.max() <= 1.0 and lengths.min() >= 0.9  # 11.4 m / 12


def test_far_apart_consecutive_points_start_a_new_chunk() -> None:
    # One "cluster" made of two groups 1 m apart (linked through points elsewhere).
    points = np.array([[0.0, 0.0], [0.05, 0.0], [0.1, 0.0], [1.1, 0.0], [1.15, 0.0]])
    labels = np.zeros(5, dtype=np.int64)
    bearings = np.linspace(0.1, 0.5, 5)
    split, n = split_clusters(points, labels, bearings, 5.0, GAP)
    assert n == 2 and len(set(split[:3])) == len(set(split[3:])) == 1
    assert split[0] != split[3]


def test_disabled_or_empty_leaves_labels_unchanged() -> None:
    pose = np.array([1.0, 1.0, 0.0])
    scan = ray_cast(_corner_walls(), pose=tuple(pose))
    for disabled in (None, 0.0):
        _, labels, split, n = _split(scan, pose, disabled)
        np.testing.assert_array_equal(split, labels)
        assert n == labels.max() + 1
    noise = np.full(4, -1, dtype=np.int64)
    out, n = split_clusters(np.zeros((4, 2)), noise, np.zeros(4), 1.0, GAP)
    assert n == 0 and out.tolist() == [-1] * 4


@pytest.mark.parametrize(
    ("value", "error"), [(-0.5, ValueError), (float("inf"), ValueError), ("1", TypeError)]
)
def test_config_rejects_bad_segment_length(value: object, error: type) -> None:
    with pytest.raises(error, match="max_segment_length"):
        PerceptionConfig(max_segment_length=value)


def test_wall_chunks_stay_static_while_the_robot_drives_along_the_wall() -> None:
    # A 6 m wall 0.6 m to the robot's left and a corner ahead; the robot drives along it at
    # 0.22 m/s, so chunk boundaries (arc length from the visible end) slide every scan.
    walls = [Box((2.0, 0.65), (3.0, 0.05), 0.0), Box((5.05, -0.5), (0.05, 1.2), 0.0)]
    rng = np.random.default_rng(4)
    perception = LocalPerception()
    frames = dynamic = 0
    for k in range(120):
        t = 0.1 * k
        pose = np.array([-0.5 + 0.22 * t, 0.0, 0.05 * np.sin(t)])
        scan = ray_cast(walls, pose=tuple(pose), noise_std=0.01, rng=rng)
        result = perception.update(scan, pose, t)
        assert result.diagnostics["n_clusters"] >= 2
        if t >= 1.0:
            frames += result.num_tracks
            dynamic += int(result.is_dynamic.sum())
    assert frames > 300
    assert dynamic == 0
