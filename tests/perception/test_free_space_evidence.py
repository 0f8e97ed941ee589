"""Free-space evidence of tracks and its verdicts (zcbf_gym.perception.free_space_evidence)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from support.scan_cases import Box, ray_cast

from zcbf_gym.perception import LocalPerception, PerceptionConfig
from zcbf_gym.perception.free_space import FreeSpaceConfig
from zcbf_gym.perception.free_space_evidence import (
    FreeSpaceCounts,
    FreeSpaceMemory,
    ScanRays,
    verdicts,
)

ROOM = [
    Box(center=(0.0, 3.1), half_extents=(3.5, 0.1), angle=0.0),
    Box(center=(0.0, -3.1), half_extents=(3.5, 0.1), angle=0.0),
    Box(center=(3.4, 0.0), half_extents=(0.1, 3.1), angle=0.0),
    Box(center=(-3.4, 0.0), half_extents=(0.1, 3.1), angle=0.0),
]
PERIOD = 0.1


def track_of(result, near: tuple[float, float]) -> int | None:
    """Row of the track whose centre is nearest to ``near`` (within 0.4 m)."""
    if result.num_tracks == 0:
        return None
    distance = np.hypot(*(result.centers - np.array(near)).T)
    row = int(np.argmin(distance))
    return row if distance[row] < 0.4 else None


def run(box_at, steps: int, config: PerceptionConfig, seed: int = 0) -> list[bool | None]:
    """Classes (None: no track there) of the track on a box at ``box_at(k)`` (``None``:
    absent), seen by a still sensor at the origin for ``steps`` scans."""
    rng = np.random.default_rng(seed)
    perception = LocalPerception(config)
    classes = []
    for k in range(steps):
        centre = box_at(k)
        scene = list(ROOM)
        if centre is not None:
            scene.append(Box(center=centre, half_extents=(0.2, 0.2), angle=0.3))
        scan = ray_cast(scene, (0.0, 0.0, 0.0), range_max=5.0, noise_std=0.01, rng=rng)
        result = perception.update(scan, np.zeros(3), k * PERIOD)
        row = None if centre is None else track_of(result, centre)
        classes.append(None if row is None else bool(result.is_dynamic[row]))
    return classes


@pytest.mark.parametrize("seed", range(3))
def test_an_object_that_appears_in_free_space_and_stays_is_never_dynamic(seed: int) -> None:
    # The box appears at scan 10 where every earlier ray passed: its points intrude into
    # the reference's free space until the reference is newer than it, 0.3 s.
    classes = run(lambda k: None if k < 10 else (1.5, 0.5), 40, PerceptionConfig(), seed)
    seen = [c for c in classes[10:] if c is not None]
    assert len(seen) >= 25 and not any(seen)


@pytest.mark.parametrize("seed", range(3))
def test_a_steady_mover_turns_dynamic_on_free_space_evidence(seed: int) -> None:
    # 0.8 m/s across the room; with the registration switched off (an impossible
    # speed floor) only the free-space evidence can turn it dynamic.
    config = PerceptionConfig(min_dynamic_speed=100.0)
    classes = run(lambda k: (-2.0 + 0.08 * k, 1.0), 30, config, seed)
    first = next(k for k, c in enumerate(classes) if c)
    # evidence from the first scan with a 0.3 s old reference, confirmed 0.3 s later
    assert first * PERIOD <= 0.8
    assert all(classes[first:])
    off = dataclasses.replace(config, free_space=None)
    assert not any(run(lambda k: (-2.0 + 0.08 * k, 1.0), 30, off, seed))


def make_counts(
    cluster_judged: list[int],
    cluster_moved: list[int],
    reference_tracks: list[int],
    lag: float,
    reference_judged: int = 10,
) -> FreeSpaceCounts:
    """Counts of clusters 0.. of this scan against a reference whose clusters belong to
    ``reference_tracks``, each with ``reference_judged`` judged points, none vacated."""
    tracks = np.array(reference_tracks, dtype=np.int64)
    reference = ScanRays(
        0.0, np.zeros((0, 2)), np.zeros(0), tracks.shape[0], np.zeros(0), np.zeros(6), np.zeros(4)
    )
    reference.track_order = np.argsort(tracks, kind="stable")
    reference.sorted_tracks = tracks[reference.track_order]
    return FreeSpaceCounts(
        np.array(cluster_judged),
        np.array(cluster_moved),
        np.full(tracks.shape[0], reference_judged),
        np.zeros(tracks.shape[0], dtype=np.int64),
        lag,
        reference,
    )


class StubEvidence:
    compiled = False

    def __init__(self, short: FreeSpaceCounts | None, older: FreeSpaceCounts | None) -> None:
        self._counts = (short, older)

    def counts(self, which: int) -> FreeSpaceCounts | None:
        return self._counts[which]

    def cut(self) -> np.ndarray:
        return np.zeros(1, dtype=bool)


def test_of_tracks_adds_the_tracks_own_reference_points() -> None:
    counts = make_counts([4, 6], [1, 5], [7, -1, 9], 0.3, reference_judged=2)
    judged, moved, in_reference = counts.of_tracks(np.array([9, 7, 8]), np.array([0, 1, 0]))
    assert judged.tolist() == [6, 8, 4] and in_reference.tolist() == [2, 2, 0]
    assert moved.tolist() == [1, 5, 1]


def veto_case(older: FreeSpaceCounts, speed: float) -> tuple[bool, bool]:
    """``(turned dynamic, vetoed)`` of track 5, quiet against a 0.3 s old reference, 2 m
    away, that the registration calls moving at ``speed`` [m/s]."""
    quiet = make_counts([20], [0], [5], 0.3)
    velocity = np.array([[speed, 0.0]])
    registered = (np.array([True]), np.array([False]), velocity, np.array([False]))
    tracks = (np.array([5]), np.array([0]), np.array([[2.0, 0.0]]), np.zeros(2))
    streak = np.full((1, 2), np.nan)
    out = verdicts(FreeSpaceConfig(), StubEvidence(quiet, older), tracks, streak, 5.0, registered)
    return bool(out[0][0]), bool(out[4][0])


def test_the_veto_cancels_a_registration_verdict_that_free_space_contradicts() -> None:
    older = make_counts([20], [0], [5], 1.0)
    # 0.6 m/s for 1 s is 0.6 m, far beyond 1.5 margins at 2 m (1.5 x 0.11 m): vetoed.
    assert veto_case(older, 0.6) == (False, True)
    # 0.1 m/s moves it 0.1 m: too slow to show, so the registration stands.
    assert veto_case(older, 0.1) == (True, False)
    # A track not in the older reference (younger than it) cannot be vetoed either.
    assert veto_case(make_counts([20], [0], [6], 1.0), 0.6) == (True, False)


def test_evidence_must_outlast_the_reference_age_and_stops_turning_static() -> None:
    config = FreeSpaceConfig()
    moving = make_counts([10], [6], [], 0.3)
    ids, clusters, centers = np.array([1]), np.array([0]), np.array([[2.0, 0.0]])
    still = (np.array([False]), np.array([True]), np.zeros((1, 2)), np.array([True]))
    streak = np.full((1, 2), np.nan)
    times, dynamic = np.arange(0.0, 0.55, 0.1), []
    for time in times:
        registered = (np.array([False]), np.array([False]), np.zeros((1, 2)), np.array([False]))
        turned, _, streak, moved, _ = verdicts(
            config,
            StubEvidence(moving, None),
            (ids, clusters, centers, np.zeros(2)),
            streak,
            time,
            registered,
        )
        assert moved[0]
        dynamic.append(bool(turned[0]))
    # first evidence at 0.0 s, confirmed once it lasted the reference's 0.3 s
    assert dynamic == [False, False, False, True, True, True]
    # a dynamic track with evidence does not turn static on the registration's word
    _, turned_static, *_ = verdicts(
        config,
        StubEvidence(moving, None),
        (ids, clusters, centers, np.zeros(2)),
        streak,
        0.6,
        still,
    )
    assert not turned_static[0]


def test_the_memory_keeps_only_the_scans_a_reference_can_come_from() -> None:
    config = FreeSpaceConfig(lag=0.3, veto_lag=1.0, max_lag=1.5)
    memory = FreeSpaceMemory(config, backend="numpy")
    points = np.array([[1.0, 0.0], [1.0, 0.1], [1.0, 0.2]])
    labels = np.zeros(3, dtype=np.int64)
    sweep = (np.full(8, 1.0), np.array([-np.pi, np.pi / 4, 0.0, 0.0, 0.0, 0.0]))
    ages = []
    for k in range(40):
        evidence = memory.observe((points, labels, 1, labels), sweep, np.pi / 4, k * PERIOD)
        ages.append(
            tuple(None if c is None else round(c.lag, 6) for c in map(evidence.counts, (0, 1)))
        )
        memory.remember(np.array([3]))
        assert len(memory._scans) <= 12
    assert ages[2] == (None, None) and ages[3] == (0.3, None) and ages[10] == (0.3, 1.0)
    assert ages[39] == (0.3, 1.0)


def test_the_compiled_short_evidence_equals_the_reference() -> None:
    # Random counts, references and streaks through both paths of verdicts.
    rng = np.random.default_rng(7)
    moved = 0
    for _ in range(20):
        n, m, r = 12, 9, 8
        short = make_counts(
            list(rng.integers(0, 30, n)),
            list(rng.integers(0, 12, n)),
            list(rng.choice(np.arange(-1, 20), m, replace=False)),
            0.3,
        )
        short.reference_judged = rng.integers(0, 30, m)
        short.reference_moved = rng.integers(0, 12, m)
        ids, clusters = rng.choice(20, r, replace=False), rng.integers(0, n, r)
        streak = np.where(rng.random((r, 2)) < 0.3, np.nan, rng.uniform(4.5, 5.0, (r, 2)))
        registered = (
            rng.random(r) < 0.5,
            rng.random(r) < 0.5,
            np.zeros((r, 2)),
            rng.random(r) < 0.5,
        )
        outputs = []
        for compiled in (False, True):
            evidence = StubEvidence(short, None)
            evidence.compiled = compiled
            outputs.append(
                verdicts(
                    FreeSpaceConfig(),
                    evidence,
                    (ids, clusters, np.zeros((r, 2)), None),
                    streak,
                    5.0,
                    registered,
                )
            )
        for a, b in zip(*outputs, strict=True):
            np.testing.assert_array_equal(a, b)
        moved += int(outputs[1][3].sum())
    assert moved > 0
