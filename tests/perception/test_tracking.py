"""Association, static/dynamic classification and lifecycle of TrackTable."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from zcbf_gym.perception.config import PerceptionConfig
from zcbf_gym.perception.tracking import TrackTable, associate

DT = 0.1


def _brute_force(track: np.ndarray, det: np.ndarray, gate: float) -> tuple[int, float]:
    """Most admissible pairs, then least total distance, by enumeration."""
    n, m = len(track), len(det)
    distance = np.hypot(*(track[:, None] - det[None]).transpose(2, 0, 1))
    best = (0, 0.0)
    small, large = (n, m) if n <= m else (m, n)
    for perm in itertools.permutations(range(large), small):
        pairs = [(i, j) if n <= m else (j, i) for i, j in zip(range(small), perm, strict=True)]
        ok = [distance[i, j] for i, j in pairs if distance[i, j] <= gate]
        if (len(ok), -sum(ok)) > (best[0], -best[1]):
            best = (len(ok), sum(ok))
    return best


@pytest.mark.parametrize("seed", range(20))
def test_associate_matches_brute_force_gated_optimum(seed: int) -> None:
    rng = np.random.default_rng(seed)
    track = rng.uniform(0, 2, size=(rng.integers(0, 5), 2))
    det = rng.uniform(0, 2, size=(rng.integers(0, 5), 2))
    rows, cols = associate(track, det, gate=0.6)
    distance = np.hypot(*(track[rows] - det[cols]).T)
    assert np.all(distance <= 0.6)
    assert len(set(rows)) == len(rows) and len(set(cols)) == len(cols)
    count, total = _brute_force(track, det, 0.6)
    assert len(rows) == count
    assert distance.sum() == pytest.approx(total, abs=1e-12)


def test_associate_follows_permutation_and_rejects_far_pairs() -> None:
    track = np.array([[0.0, 0.0], [1.0, 0.0], [5.0, 5.0]])
    det = np.array([[1.05, 0.0], [0.0, 0.05], [9.0, 9.0]])
    rows, cols = associate(track, det, gate=0.5)
    assert dict(zip(rows.tolist(), cols.tolist(), strict=True)) == {0: 1, 1: 0}


def _arc(center: np.ndarray, radius: float, viewer: np.ndarray, n: int = 15) -> np.ndarray:
    """Points on the half of a circle that faces ``viewer``, in angular order."""
    facing = np.arctan2(*(viewer - center)[::-1])
    phi = facing + np.linspace(-1.2, 1.2, n)
    return center + radius * np.column_stack((np.cos(phi), np.sin(phi)))


def _step_circle(
    table: TrackTable, center: np.ndarray, t: float, radius: float = 0.2
) -> np.ndarray:
    points = _arc(center, radius, np.zeros(2))
    detection = np.array([[*center, radius, radius * 0.9, 0.3]])
    return table.step(detection, t, points, np.zeros(len(points), dtype=np.int64))


def test_jittered_static_obstacle_stays_static_with_one_id() -> None:
    rng = np.random.default_rng(0)
    table = TrackTable(PerceptionConfig())
    for k in range(100):
        ids = _step_circle(table, np.array([2.0, 1.0]) + rng.normal(scale=0.008, size=2), k * DT)
        assert ids.tolist() == [0]
        assert not table.is_dynamic[0]
    assert table.ages[0] == 99


def test_moving_obstacle_turns_dynamic_quickly_and_estimates_velocity() -> None:
    rng = np.random.default_rng(1)
    table = TrackTable(PerceptionConfig())
    velocity = np.array([0.4, -0.2])
    turned = None
    for k in range(40):
        center = np.array([1.0, 1.0]) + velocity * k * DT + rng.normal(scale=0.005, size=2)
        _step_circle(table, center, k * DT)
        if turned is None and table.is_dynamic[0]:
            turned = k * DT
    assert turned is not None and turned <= 1.0
    np.testing.assert_allclose(table.velocities()[0], velocity, atol=0.05)
    assert table.covariances()[0].trace() > 0


def test_slow_mover_turns_dynamic_within_a_second_and_its_jittered_twin_does_not() -> None:
    # 0.07 m/s (7 mm per scan), range noise 5 mm on every point: the ellipse-centre jitter
    # of a partly seen obstacle is as large as a scan's motion.
    rng = np.random.default_rng(2)
    table = TrackTable(PerceptionConfig())
    velocity = np.array([0.05, 0.05])
    turned = None
    for k in range(30):
        moving = np.array([2.0, 0.5]) + velocity * k * DT
        still = np.array([-1.0, 2.0])
        points = np.concatenate((_arc(moving, 0.2, np.zeros(2)), _arc(still, 0.2, np.zeros(2))))
        points += rng.normal(scale=0.005, size=points.shape)
        detections = np.array(
            [[*moving + rng.normal(0, 0.01, 2), 0.2, 0.1, 0.3], [*still, 0.2, 0.1, 0.3]]
        )
        table.step(detections, k * DT, points, np.repeat([0, 1], 15))
        if turned is None and table.is_dynamic[0]:
            turned = k * DT
        assert not table.is_dynamic[1]
    assert turned is not None and turned <= 1.0 + 1e-9
    np.testing.assert_allclose(table.velocities()[0], velocity, atol=0.03)


def test_missed_dynamic_track_coasts_then_is_dropped() -> None:
    config = PerceptionConfig(max_missed=3)
    table = TrackTable(config)
    velocity = np.array([0.5, 0.0])
    for k in range(30):
        _step_circle(table, np.array([0.0, 1.0]) + velocity * k * DT, k * DT)
    assert table.is_dynamic[0]
    last = table.ellipses[0, :2].copy()
    empty = np.zeros((0, 5)), np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    for miss in range(1, 4):
        table.step(empty[0], (29 + miss) * DT, empty[1], empty[2])
        assert table.missed.tolist() == [miss]
        np.testing.assert_allclose(table.ellipses[0, :2], last + velocity * miss * DT, atol=0.03)
    table.step(empty[0], 33 * DT, empty[1], empty[2])
    assert table.num_tracks == 0


def test_new_detections_get_new_monotonic_ids() -> None:
    table = TrackTable(PerceptionConfig())
    _step_circle(table, np.array([1.0, 0.0]), 0.0)
    points = np.concatenate(
        (_arc(np.array([1.0, 0.0]), 0.2, np.zeros(2)), _arc(np.array([3.0, 0]), 0.2, np.zeros(2)))
    )
    detections = np.array([[1.0, 0.0, 0.2, 0.18, 0.3], [3.0, 0.0, 0.2, 0.18, 0.3]])
    ids = table.step(detections, DT, points, np.repeat([0, 1], 15))
    assert ids.tolist() == [0, 1]
    assert table.ids.tolist() == [0, 1]


def test_predict_extrapolates_dynamic_and_holds_static_without_changing_state() -> None:
    table = TrackTable(PerceptionConfig())
    velocity = np.array([0.3, 0.1])

    def points(c: np.ndarray) -> np.ndarray:
        return np.concatenate(
            (_arc(c, 0.2, np.zeros(2)), _arc(np.array([-2.0, 0]), 0.3, np.zeros(2)))
        )

    for k in range(30):
        c = np.array([1.0, 1.0]) + velocity * k * DT
        detections = np.array([[*c, 0.2, 0.18, 0.3], [-2.0, 0.0, 0.3, 0.29, 0.0]])
        table.step(detections, k * DT, points(c), np.repeat([0, 1], 15))
    assert table.is_dynamic.tolist() == [True, False]
    before = (table.ellipses.copy(), table.velocities().copy(), table.covariances().copy())
    horizon = table.predict(10, DT)
    assert horizon.shape == (2, 10, 5)
    for k in range(10):
        np.testing.assert_allclose(
            horizon[0, k, :2], table.ellipses[0, :2] + velocity * (k + 1) * DT, atol=0.02
        )
    np.testing.assert_array_equal(horizon[1], np.repeat(table.ellipses[1:2], 10, axis=0))
    np.testing.assert_array_equal(table.predict(10, DT), horizon)
    for a, b in zip(before, (table.ellipses, table.velocities(), table.covariances()), strict=True):
        np.testing.assert_array_equal(a, b)


def _step_circles(
    table: TrackTable, centers: list, t: float, origin: np.ndarray | None = None
) -> np.ndarray:
    """One scan seeing circles (r = 0.2 m) at ``centers``, in that (detection) order."""
    arcs = [_arc(np.asarray(c, dtype=float), 0.2, np.zeros(2)) for c in centers]
    points = np.concatenate(arcs) if arcs else np.zeros((0, 2))
    labels = np.repeat(np.arange(len(centers)), 15)
    detections = np.array([[*c, 0.2, 0.18, 0.3] for c in centers]).reshape(-1, 5)
    return table.step(detections, t, points, labels, origin)


A, B, C, D, E, F, G = ((2.0 * k, 0.0) for k in range(1, 8))


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_cap_drops_the_longest_missed_tracks_first_then_refuses_far_detections(
    backend: str,
) -> None:
    table = TrackTable(PerceptionConfig(backend=backend, max_tracks=3))
    assert _step_circles(table, [A, B, C], 0.0).tolist() == [0, 1, 2]
    _step_circles(table, [A, B], DT)  # C missed once
    # C (missed 2) goes before B (missed 1) to make room for D.
    assert _step_circles(table, [A, D], 2 * DT).tolist() == [0, 3]
    assert table.ids.tolist() == [0, 1, 3] and table.missed.tolist() == [0, 1, 0]
    assert (table.n_tracks_capped, table.n_detections_capped) == (1, 0)
    # B and D both missed (2 and 1 scans) make room for E and F; A (seen) stays.
    assert _step_circles(table, [A, F, E], 3 * DT).tolist() == [0, 4, 5]
    assert table.ids.tolist() == [0, 4, 5]
    assert table.n_tracks_capped == 2
    # Four detections for three tracks: only the three nearest the sensor (G, F, D) take
    # part, so A is refused (and its track misses); E and then A, both missed once, make
    # room for G and D (the younger first).
    ids = _step_circles(table, [G, A, F, D], 4 * DT, origin=np.array([13.0, 0.0]))
    assert ids.tolist() == [6, -1, 4, 7]
    assert table.ids.tolist() == [4, 6, 7]
    assert (table.n_tracks_capped, table.n_detections_capped) == (2, 1)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_cap_among_equal_misses_drops_the_youngest_and_never_a_seen_track(
    backend: str,
) -> None:
    table = TrackTable(PerceptionConfig(backend=backend, max_tracks=3))
    _step_circles(table, [A, B, C], 0.0)
    # B and C both missed once: the younger (C, the newer id) goes.
    assert _step_circles(table, [A, D], DT).tolist() == [0, 3]
    assert table.ids.tolist() == [0, 1, 3]
    # All three seen: without an origin, the last new detections in scan order are refused.
    ids = _step_circles(table, [A, B, D, E, F], 2 * DT)
    assert ids.tolist() == [0, 1, 3, -1, -1]
    assert table.ids.tolist() == [0, 1, 3]
    assert (table.n_tracks_capped, table.n_detections_capped) == (0, 2)


def test_max_tracks_must_be_positive() -> None:
    with pytest.raises(ValueError, match=r"max_tracks must be an int in \[1, "):
        PerceptionConfig(max_tracks=0)
    with pytest.raises(TypeError, match="max_tracks must be an int"):
        PerceptionConfig(max_tracks=12.5)
