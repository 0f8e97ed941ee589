"""Tests for zcbf_gym.envs.motions: closed-form paths, regions, random walk statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zcbf_gym.envs.geometry import world_vertices
from zcbf_gym.envs.motions import ObstacleMotions, body_extents, fold
from zcbf_gym.envs.scenario import (
    Bounce,
    Box,
    Circle,
    Obstacle,
    Orbit,
    Polygon,
    RandomWalk,
    Waypoints,
)

DT = 0.025


def rollout(obstacles, substeps: int, seed: int = 0, chunk: int = 4) -> np.ndarray:
    """Positions (substeps + 1, n, 2) in scenario order of the moving obstacles."""
    motions = ObstacleMotions(obstacles, DT, np.random.default_rng(seed))
    rng = np.random.default_rng(seed + 1)
    trace = [motions.positions.copy()]
    for _ in range(substeps // chunk):
        positions, _ = motions.advance(chunk, rng)
        trace.extend(positions.copy())
        motions.commit(chunk)
    out = np.array(trace)
    inverse = np.argsort(motions.order)
    return out[:, inverse]


def test_fold_is_a_triangle_wave() -> None:
    x = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, -0.5, 4.25])
    out = np.empty_like(x)
    fold(x, np.full_like(x, 1.0), out=out)
    np.testing.assert_allclose(out, [0, 0.5, 1, 0.5, 0, 0.5, 1, 0.5, 0.25])


def test_body_extents_of_rotated_box() -> None:
    obstacle = Obstacle(Box(2.0, 1.0), (3.0, 4.0), angle=math.pi / 2)
    low, high = body_extents(obstacle)
    np.testing.assert_allclose(low, [-0.5, -1.0], atol=1e-15)
    np.testing.assert_allclose(high, [0.5, 1.0], atol=1e-15)


def bounce_by_events(x0: float, v: float, lo: float, hi: float, t: float) -> float:
    """Independent 1-D reflection: walk from wall to wall event by event."""
    x, remaining = x0, t
    while remaining > 0:
        wall = hi if v > 0 else lo
        to_wall = (wall - x) / v if v != 0 else math.inf
        if to_wall >= remaining:
            return x + v * remaining
        x, remaining, v = wall, remaining - to_wall, -v
    return x


def test_bounce_matches_event_driven_reflection() -> None:
    obstacle = Obstacle(Circle(0.2), (1.0, 1.0), motion=Bounce((0.7, -0.3), (0.0, 0.0, 3.0, 2.0)))
    trace = rollout([obstacle], 4000)
    for k in range(0, 4001, 37):
        t = k * DT
        expected = (
            bounce_by_events(1.0, 0.7, 0.2, 2.8, t),
            bounce_by_events(1.0, -0.3, 0.2, 1.8, t),
        )
        np.testing.assert_allclose(trace[k, 0], expected, atol=1e-9)


def test_regions_bound_the_rotated_body_over_long_rollouts() -> None:
    region = (1.0, 2.0, 4.0, 4.5)
    tri = Polygon(((0.0, 0.0), (0.6, 0.1), (0.1, 0.4)))  # origin is a vertex: asymmetric
    obstacles = [
        Obstacle(Box(0.8, 0.3), (2.0, 3.0), angle=0.4, motion=Bounce((0.9, 0.55), region)),
        Obstacle(tri, (2.5, 3.0), angle=2.0, motion=RandomWalk(0.6, region, 3.0)),
        Obstacle(tri, (2.5, 3.0), angle=-1.0, motion=Bounce((-0.35, 1.1), region)),
    ]
    trace = rollout(obstacles, 20000)
    for i, obstacle in enumerate(obstacles):
        offsets = world_vertices(obstacle) - np.asarray(obstacle.position)
        corners = trace[:, i, None, :] + offsets  # (T, k, 2)
        assert corners[..., 0].min() >= region[0] - 1e-9
        assert corners[..., 1].min() >= region[1] - 1e-9
        assert corners[..., 0].max() <= region[2] + 1e-9
        assert corners[..., 1].max() <= region[3] + 1e-9
        # ...and the body really does reach the region's edges (reflection, not sticking).
        assert corners[..., 0].min() < region[0] + 0.05
        assert corners[..., 0].max() > region[2] - 0.05


def distance_to_polyline(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    a, b = path[:-1], path[1:]
    d = b - a
    rel = points[:, None, :] - a[None]
    u = np.clip(np.sum(rel * d, axis=-1) / np.sum(d * d, axis=-1), 0.0, 1.0)
    closest = a[None] + u[..., None] * d[None]
    return np.min(np.linalg.norm(points[:, None, :] - closest, axis=-1), axis=1)


def test_waypoints_ping_pong_on_the_polyline() -> None:
    path = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]])  # length 7
    obstacle = Obstacle(Circle(0.1), (0.0, 0.0), motion=Waypoints(((3.0, 0.0), (3.0, 4.0)), 0.5))
    trace = rollout([obstacle], 2400)[:, 0]  # 60 s = 30 m of travel: ~4 legs
    assert distance_to_polyline(trace, path).max() < 1e-12
    # End after 14 s, back at the start after 28 s, at the corner after 6 s and 22 s.
    for t, expected in [
        (14.0, (3, 4)),
        (28.0, (0, 0)),
        (6.0, (3, 0)),
        (22.0, (3, 0)),
        (2.0, (1, 0)),
    ]:
        np.testing.assert_allclose(trace[round(t / DT)], expected, atol=1e-12)
    # Constant speed along the path: straight-line steps of speed * dt away from corners.
    steps = np.linalg.norm(np.diff(trace, axis=0), axis=1)
    assert np.all(steps <= 0.5 * DT + 1e-12)
    assert np.median(steps) == pytest.approx(0.5 * DT, abs=1e-12)


def test_orbit_is_a_translating_circle() -> None:
    obstacle = Obstacle(Box(0.3, 0.2), (2.0, 1.0), angle=0.3, motion=Orbit((1.0, 1.0), -0.8))
    trace = rollout([obstacle], 1000)[:, 0]
    rel = trace - np.array([1.0, 1.0])
    np.testing.assert_allclose(np.hypot(rel[:, 0], rel[:, 1]), 1.0, atol=1e-14)
    angles = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    np.testing.assert_allclose(angles, -0.8 * DT * np.arange(1001), atol=1e-12)


def test_random_walk_statistics() -> None:
    region = (0.0, 0.0, 100.0, 100.0)  # large: reflections are rare
    noise, speed = 1.5, 0.4
    walkers = [
        Obstacle(Circle(0.1), (50.0, 50.0), motion=RandomWalk(speed, region, noise))
        for _ in range(40)
    ]
    motions = ObstacleMotions(walkers, DT, np.random.default_rng(3))
    rng = np.random.default_rng(4)
    positions, _ = motions.advance(2000, rng)
    trace = np.concatenate((np.full((1, 40, 2), 50.0), positions))
    moves = np.diff(trace, axis=0)
    np.testing.assert_allclose(np.linalg.norm(moves, axis=-1), speed * DT, rtol=1e-9)
    headings = np.arctan2(moves[..., 1], moves[..., 0])
    increments = np.angle(np.exp(1j * np.diff(headings, axis=0))).ravel()
    expected = noise * math.sqrt(DT)
    # 78k samples: the sample std is within ~1% of the truth.
    assert np.std(increments) == pytest.approx(expected, rel=0.02)
    assert abs(np.mean(increments)) < 4 * expected / math.sqrt(increments.size)
    # Initial headings are spread over the circle (drawn from the construction rng).
    first = headings[0]
    assert abs(np.mean(np.exp(1j * first))) < 0.5


def test_random_walk_uses_only_the_given_generators() -> None:
    walker = Obstacle(Circle(0.1), (1.0, 1.0), motion=RandomWalk(0.3, (0.0, 0.0, 2.0, 2.0)))
    a = rollout([walker], 400, seed=7)
    b = rollout([walker], 400, seed=7)
    c = rollout([walker], 400, seed=8)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_partial_commit_continues_the_same_deterministic_path() -> None:
    obstacles = [
        Obstacle(Circle(0.1), (1.0, 1.0), motion=Bounce((0.3, 0.2), (0.0, 0.0, 2.0, 2.0))),
        Obstacle(Circle(0.1), (5.0, 1.0), motion=Orbit((5.0, 2.0), 0.5)),
        Obstacle(Circle(0.1), (8.0, 1.0), motion=Waypoints(((9.0, 1.0),), 0.2)),
    ]
    reference = rollout(obstacles, 400, chunk=1)
    motions = ObstacleMotions(obstacles, DT, np.random.default_rng(0))
    motions.block = 7  # odd block size: refills land mid control period
    rng = np.random.default_rng(0)
    inverse = np.argsort(motions.order)
    while motions.substep < 380:
        positions, velocities = motions.advance(4, rng)
        np.testing.assert_allclose(
            np.array(velocities) * DT,
            positions - np.concatenate(([motions.positions], positions[:-1])),
        )
        used = 1 + motions.substep % 3  # 1, 2 or 3 of 4 substeps "happen"
        motions.commit(used)
        np.testing.assert_array_equal(motions.positions[inverse], reference[motions.substep])


def test_velocities_match_motion_definitions() -> None:
    obstacles = [
        Obstacle(Circle(0.1), (1.0, 1.0), motion=Bounce((0.3, -0.2), (0.0, 0.0, 2.0, 2.0))),
        Obstacle(Circle(0.1), (5.0, 1.0), motion=Orbit((5.0, 2.0), 0.5)),
        Obstacle(Circle(0.1), (8.0, 1.0), motion=Waypoints(((9.0, 1.0), (9.0, 3.0)), 0.2)),
        Obstacle(Circle(0.1), (12.0, 1.0), motion=RandomWalk(0.3, (10.0, 0.0, 14.0, 2.0))),
    ]
    motions = ObstacleMotions(obstacles, DT, np.random.default_rng(0))
    inverse = np.argsort(motions.order)
    v = motions.velocities()[inverse]
    np.testing.assert_allclose(v[0], [0.3, -0.2])
    np.testing.assert_allclose(v[1], [0.5, 0.0], atol=1e-15)  # omega x (0, -1)
    np.testing.assert_allclose(v[2], [0.2, 0.0])
    assert np.linalg.norm(v[3]) == pytest.approx(0.3)
    rng = np.random.default_rng(1)
    for _ in range(300):
        before = motions.positions[inverse].copy()
        motions.advance(1, rng)
        motions.commit(1)
        after = motions.velocities()[inverse]
        finite = (motions.positions[inverse] - before) / DT
        # Away from turning points the finite difference equals the velocity.
        for i in range(4):
            if np.linalg.norm(after[i] - v[i]) < 1e-9 and i != 3:
                np.testing.assert_allclose(finite[i], after[i], atol=1e-9)
        v = after
    # After 300 substeps (7.5 s) the bounce reflected in y at least once.
    assert v[0][1] > 0


def test_invalid_dt_rejected() -> None:
    with pytest.raises(ValueError, match="dt"):
        ObstacleMotions([], 0.0, np.random.default_rng(0))
