"""Trajectories of the moving obstacles, vectorized over obstacles and substeps.

Every moving obstacle translates (it never spins) along a path that keeps its body inside
its swept region (:func:`zcbf_gym.envs.geometry.swept_shapes`):

- :class:`~zcbf_gym.envs.scenario.Bounce`: ``p(t) = fold(p0 + v t)``, where ``fold`` is the
  triangle wave that reflects the centre off the walls of the region shrunk by the body's
  exact bounding box;
- :class:`~zcbf_gym.envs.scenario.Waypoints`: the arc length ``s(t) = fold(speed t)`` on
  ``[0, L]`` (ping-pong), mapped to the polyline by linear interpolation;
- :class:`~zcbf_gym.envs.scenario.Orbit`: ``p(t) = c + R (cos(phi0 + w t), sin(phi0 + w t))``;
- :class:`~zcbf_gym.envs.scenario.RandomWalk`: the heading takes a Gaussian increment of
  standard deviation ``heading_noise * sqrt(dt)`` per substep and the centre moves straight
  at ``speed`` within the substep; reflection is again a fold of the unfolded walk (the
  heading diffusion is isotropic, so folding is the same process as reflecting).

The deterministic motions are closed-form in the integer substep count, so they never
drift and ``same seed -> same trajectory`` holds bit for bit. Only RandomWalk draws from
the generator (its initial heading at construction and one normal per substep).
Positions are exact at substep instants; between them the world moves bodies in straight
lines (a chord of the path), which stays inside the swept shapes except for a corner cut
at a waypoint no deeper than ``speed * dt``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from zcbf_gym.envs.geometry import body_vertices, world_vertices
from zcbf_gym.envs.scenario import Bounce, Circle, Obstacle, Orbit, RandomWalk, Waypoints

MOTION_ORDER: tuple[type, ...] = (Bounce, Waypoints, Orbit, RandomWalk)
"""Moving obstacles are grouped by motion type in this order (see :attr:`ObstacleMotions.order`)."""


def body_extents(obstacle: Obstacle) -> tuple[np.ndarray, np.ndarray]:
    """Exact axis-aligned bounding box of the body relative to its centre: ``(low, high)``,
    each ``(2,)`` [m] (``low <= 0 <= high`` for shapes containing their origin)."""
    if isinstance(obstacle.shape, Circle):
        r = float(obstacle.shape.radius)
        return np.array([-r, -r]), np.array([r, r])
    assert body_vertices(obstacle.shape) is not None
    offsets = world_vertices(obstacle) - np.asarray(obstacle.position, dtype=np.float64)
    return offsets.min(axis=0), offsets.max(axis=0)


def fold(unfolded: np.ndarray, width: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Triangle wave: reflect ``unfolded`` (>= 0 or any real) into ``[0, width]``.

    ``m = unfolded mod 2 width``; the result is ``m`` on the way out and ``2 width - m`` on
    the way back.
    """
    period = 2.0 * width
    np.mod(unfolded, period, out=out)
    np.subtract(out, width, out=out)
    np.abs(out, out=out)
    np.subtract(width, out, out=out)
    return out


class ObstacleMotions:
    """All moving obstacles of a scenario, advanced together in fixed substeps.

    Args:
        obstacles: the scenario's obstacles; static ones are skipped.
        dt: physics substep [s], > 0.
        rng: generator for the random walks (initial headings are drawn here).

    Attributes:
        order: indices into ``obstacles`` of the moving obstacles, grouped by motion type
            (:data:`MOTION_ORDER`); rows of every array below follow this order.
        positions: current centres ``(n, 2)`` [m] (read-only view, updated in place).
        substep: number of substeps committed so far.
    """

    def __init__(self, obstacles: Sequence[Obstacle], dt: float, rng: np.random.Generator) -> None:
        if not math.isfinite(dt) or dt <= 0.0:
            raise ValueError(f"ObstacleMotions.dt must be finite and > 0, got {dt}")
        self.dt = float(dt)
        groups = [
            [i for i, o in enumerate(obstacles) if isinstance(o.motion, kind)]
            for kind in MOTION_ORDER
        ]
        self.order = np.array([i for g in groups for i in g], dtype=np.intp)
        sizes = [len(g) for g in groups]
        bounds = np.cumsum([0, *sizes])
        self._slices = [slice(int(a), int(b)) for a, b in itertools.pairwise(bounds)]
        self._moving = [obstacles[i] for i in self.order]
        self.substep = 0
        n = len(self._moving)
        self._positions = np.array([o.position for o in self._moving], dtype=np.float64)
        self._positions = self._positions.reshape(n, 2)
        self.positions = self._positions.view()
        self.positions.flags.writeable = False
        self._setup_bounce(self._group(0))
        self._setup_waypoints(self._group(1))
        self._setup_orbit(self._group(2))
        self._setup_random_walk(self._group(3), rng)
        self.block = 64
        """Substeps computed ahead per block (see :meth:`advance`)."""
        self._block = np.empty((0, n, 2))
        self._block_size = 0
        self._cursor = 0

    @property
    def count(self) -> int:
        """Number of moving obstacles."""
        return len(self._moving)

    def _group(self, k: int) -> list[Obstacle]:
        return self._moving[self._slices[k]]

    # ------------------------------------------------------------ setup per type
    def _setup_bounce(self, group: list[Obstacle]) -> None:
        self._bounce_lo, self._bounce_width, self._bounce_start = _reflecting_box(group)
        self._bounce_v = np.array([o.motion.velocity for o in group], dtype=float).reshape(-1, 2)

    def _setup_waypoints(self, group: list[Obstacle]) -> None:
        # Concatenate the polylines, each on its own stretch of one increasing arc-length
        # axis, so a single np.interp call serves them all.
        knots, xs, ys, offsets, lengths, speeds = [], [], [], [], [], []
        offset = 0.0
        for obstacle in group:
            motion = obstacle.motion
            assert isinstance(motion, Waypoints)
            path = np.array([obstacle.position, *motion.points], dtype=np.float64)
            arc = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))))
            knots.append(arc + offset)
            xs.append(path[:, 0])
            ys.append(path[:, 1])
            offsets.append(offset)
            lengths.append(arc[-1])
            speeds.append(float(motion.speed))
            offset += arc[-1] + 1.0
        cat = np.concatenate if group else (lambda _: np.zeros(0))
        self._wp_knots, self._wp_x, self._wp_y = cat(knots), cat(xs), cat(ys)
        self._wp_offset = np.array(offsets)
        self._wp_length = np.array(lengths)
        self._wp_speed = np.array(speeds)

    def _setup_orbit(self, group: list[Obstacle]) -> None:
        centres = np.array([o.motion.center for o in group], dtype=float).reshape(-1, 2)
        starts = np.array([o.position for o in group], dtype=float).reshape(-1, 2)
        rel = starts - centres
        self._orbit_centre = centres
        self._orbit_radius = np.hypot(rel[:, 0], rel[:, 1])
        self._orbit_phase = np.arctan2(rel[:, 1], rel[:, 0])
        self._orbit_rate = np.array([o.motion.angular_speed for o in group], dtype=float)

    def _setup_random_walk(self, group: list[Obstacle], rng: np.random.Generator) -> None:
        self._walk_lo, self._walk_width, self._walk_unfolded = _reflecting_box(group)
        self._walk_speed = np.array([o.motion.speed for o in group], dtype=float)
        self._walk_noise = np.array([o.motion.heading_noise for o in group], dtype=float)
        self._walk_heading = rng.uniform(-math.pi, math.pi, size=len(group))
        self._walk_block_heading: np.ndarray | None = None
        self._walk_block_unfolded = self._walk_unfolded

    # ------------------------------------------------------------ stepping
    def advance(
        self, count: int, rng: np.random.Generator
    ) -> tuple[np.ndarray, list[list[tuple[float, float]]]]:
        """The next ``count`` substeps, without committing them.

        Trajectories are computed ahead in blocks of ``block`` substeps (one vectorized
        pass per block instead of a dozen small numpy calls per control period), so this
        is usually a slice.

        Returns:
            ``(positions, velocities)``: centres after each substep ``(count, n, 2)`` [m]
            (a view, valid until the next call) and, per substep, the average velocity
            ``(vx, vy)`` [m/s] of each obstacle over it as Python floats. Call
            :meth:`commit` with how many substeps happened.
        """
        path = self.advance_path(count, rng)
        return path[1:], (np.diff(path, axis=0) / self.dt).tolist()

    def advance_path(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """Centres now and after each of the next ``count`` substeps ``(count + 1, n, 2)``
        [m] (a view, valid until the next call), without committing them (see
        :meth:`advance`)."""
        if count < 1:
            raise ValueError(f"ObstacleMotions.advance count must be >= 1, got {count}")
        if self._cursor + count > self._block_size:
            self._fill(max(count, self.block), rng)
        start = self._cursor
        return self._block[start : start + 1 + count]

    def commit(self, count: int) -> None:
        """Accept the first ``count`` substeps of the last :meth:`advance`."""
        if count <= 0:
            return
        if self._cursor + count > self._block_size:
            raise ValueError("ObstacleMotions.commit: more substeps than the last advance")
        self._cursor += count
        self.substep += count
        self._positions[:] = self._block[self._cursor]

    def _fill(self, size: int, rng: np.random.Generator) -> None:
        """Compute the ``size`` substeps after the committed one into a fresh block."""
        n = self.count
        walk = self._slices[3]
        heading, unfolded = self._walk_state()
        block = np.empty((size + 1, n, 2))
        block[0] = self._positions
        steps = np.arange(self.substep + 1, self.substep + size + 1, dtype=np.float64)
        times = steps * self.dt
        rows = block[1:]
        bounce, waypoints, orbit = self._slices[:3]
        if bounce.stop > bounce.start:
            unfolded_bounce = self._bounce_start + times[:, None, None] * self._bounce_v
            fold(unfolded_bounce, self._bounce_width, out=rows[:, bounce])
            rows[:, bounce] += self._bounce_lo
        if waypoints.stop > waypoints.start:
            arc = np.empty((size, waypoints.stop - waypoints.start))
            fold(times[:, None] * self._wp_speed, self._wp_length, out=arc)
            arc += self._wp_offset
            rows[:, waypoints, 0] = np.interp(arc, self._wp_knots, self._wp_x)
            rows[:, waypoints, 1] = np.interp(arc, self._wp_knots, self._wp_y)
        if orbit.stop > orbit.start:
            phase = self._orbit_phase + times[:, None] * self._orbit_rate
            rows[:, orbit, 0] = self._orbit_centre[:, 0] + self._orbit_radius * np.cos(phase)
            rows[:, orbit, 1] = self._orbit_centre[:, 1] + self._orbit_radius * np.sin(phase)
        if walk.stop > walk.start:
            self._fill_walk(size, rng, heading, unfolded, rows[:, walk])
        self._block = block
        self._block_size = size
        self._cursor = 0

    def _fill_walk(
        self,
        size: int,
        rng: np.random.Generator,
        heading: np.ndarray,
        unfolded: np.ndarray,
        out: np.ndarray,
    ) -> None:
        n = heading.shape[0]
        increments = rng.standard_normal((size, n))
        increments *= self._walk_noise * math.sqrt(self.dt)
        headings = np.empty((size + 1, n))
        headings[0] = heading
        np.cumsum(increments, axis=0, out=headings[1:])
        headings[1:] += heading
        stride = self._walk_speed * self.dt
        paths = np.empty((size + 1, n, 2))
        # Keep the unfolded walk bounded: fold is periodic with period 2 * width.
        paths[0] = np.mod(unfolded, 2.0 * np.where(self._walk_width > 0.0, self._walk_width, 1.0))
        paths[1:, :, 0] = np.cos(headings[1:]) * stride
        paths[1:, :, 1] = np.sin(headings[1:]) * stride
        np.cumsum(paths, axis=0, out=paths)
        fold(paths[1:], self._walk_width, out=out)
        out += self._walk_lo
        self._walk_block_heading = headings
        self._walk_block_unfolded = paths

    def _walk_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Heading [rad] and unfolded position of each random walk at the committed substep."""
        if self._walk_block_heading is not None:
            return (
                self._walk_block_heading[self._cursor],
                self._walk_block_unfolded[self._cursor],
            )
        return self._walk_heading, self._walk_unfolded

    def velocities(self) -> np.ndarray:
        """Instantaneous centre velocities ``(n, 2)`` [m/s] at the current substep (fresh)."""
        result = np.zeros((self.count, 2))
        t = self.substep * self.dt
        bounce, waypoints, orbit, walk = self._slices
        if bounce.stop > bounce.start:
            unfolded = self._bounce_start + t * self._bounce_v
            result[bounce] = self._bounce_v * _fold_sign(unfolded, self._bounce_width)
        if waypoints.stop > waypoints.start:
            result[waypoints] = self._waypoint_velocities(t)
        if orbit.stop > orbit.start:
            rel = self._positions[orbit] - self._orbit_centre
            result[orbit, 0] = -self._orbit_rate * rel[:, 1]
            result[orbit, 1] = self._orbit_rate * rel[:, 0]
        if walk.stop > walk.start:
            heading, unfolded = self._walk_state()
            direction = np.column_stack((np.cos(heading), np.sin(heading)))
            sign = _fold_sign(unfolded, self._walk_width)
            result[walk] = self._walk_speed[:, None] * direction * sign
        return result

    def _waypoint_velocities(self, t: float) -> np.ndarray:
        unfolded = t * self._wp_speed
        arc = np.empty_like(unfolded)
        fold(unfolded, self._wp_length, out=arc)
        arc += self._wp_offset
        sign = _fold_sign(unfolded, self._wp_length)
        # Segment containing the point (the one it is about to traverse in its direction).
        idx = np.where(
            sign > 0,
            np.searchsorted(self._wp_knots, arc, side="right"),
            np.searchsorted(self._wp_knots, arc, side="left"),
        )
        idx = np.clip(idx, 1, len(self._wp_knots) - 1)
        dx = self._wp_x[idx] - self._wp_x[idx - 1]
        dy = self._wp_y[idx] - self._wp_y[idx - 1]
        norm = np.hypot(dx, dy)
        norm[norm == 0.0] = np.inf
        return (self._wp_speed * sign / norm)[:, None] * np.column_stack((dx, dy))


def _fold_sign(unfolded: np.ndarray, width: np.ndarray) -> np.ndarray:
    """+1 where the fold is on its way out (increasing), -1 on the way back."""
    safe = np.where(width > 0.0, width, 1.0)
    return np.where(np.mod(unfolded, 2.0 * safe) < safe, 1.0, -1.0)


def _reflecting_box(group: list[Obstacle]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(lo, width, start)`` per obstacle, ``(n, 2)`` each: the centre ranges over
    ``[lo, lo + width]``, the region shrunk by the body's exact bounding box, and starts at
    ``lo + start``."""
    lo, width, start = (np.zeros((len(group), 2)) for _ in range(3))
    for row, obstacle in enumerate(group):
        low, high = body_extents(obstacle)
        x0, y0, x1, y1 = obstacle.motion.region  # type: ignore[union-attr]
        lo[row] = (x0 - low[0], y0 - low[1])
        width[row] = np.maximum(np.array([x1, y1]) - high - lo[row], 0.0)
        start[row] = np.clip(np.asarray(obstacle.position) - lo[row], 0.0, width[row])
    return lo, width, start
