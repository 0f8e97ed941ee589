"""The motions along a fixed path: :class:`Waypoints` (a polyline) and :class:`Orbit` (a circle).

- :class:`Waypoints`: the arc length ``s(t) = fold(speed t)`` on ``[0, L]`` (ping-pong,
  :func:`~zcbf_gym.envs.motion_base.fold`), mapped to the polyline by linear
  interpolation; swept by capsules of the body's bounding radius along the polyline.
- :class:`Orbit`: ``p(t) = c + R (cos(phi0 + w t), sin(phi0 + w t))``; swept by a ring of
  :data:`ORBIT_CHORDS` chord capsules whose radius is the bounding radius plus the chord
  sagitta, so they also cover the arcs.

Both are closed-form in the integer substep count, so they never drift. Between substep
instants the world moves bodies in straight lines (a chord of the path), which stays
inside the swept area except for a corner cut at a waypoint no deeper than ``speed * dt``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from zcbf_gym.common.validation import check_points, check_real, check_reals
from zcbf_gym.envs.motion_base import (
    Motion,
    MotionStepper,
    check_positive_speed,
    check_speed,
    fold,
    fold_sign,
)
from zcbf_gym.envs.shapes import bounding_radius
from zcbf_gym.envs.swept_area import Bounds, Capsule, Piece

if TYPE_CHECKING:
    from zcbf_gym.envs.scenario import Obstacle

Vec2 = tuple[float, float]

ORBIT_CHORDS = 32
"""Number of chord capsules that cover an :class:`Orbit` path (see :meth:`Orbit.swept_area`)."""


# ---------------------------------------------------------------- waypoints
class _WaypointStepper(MotionStepper):
    def __init__(self, obstacles: Sequence[Obstacle], dt: float, rng: np.random.Generator) -> None:
        # Concatenate the polylines, each on its own stretch of one increasing arc-length
        # axis, so a single np.interp call serves them all.
        knots, xs, ys, offsets, lengths, speeds = [], [], [], [], [], []
        offset = 0.0
        for obstacle in obstacles:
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
        self.knots, self.x, self.y = np.concatenate(knots), np.concatenate(xs), np.concatenate(ys)
        self.offset = np.array(offsets)
        self.length = np.array(lengths)
        self.speed = np.array(speeds)

    def fill(self, times: np.ndarray, rng: np.random.Generator, out: np.ndarray) -> None:
        arc = np.empty((times.shape[0], self.speed.shape[0]))
        fold(times[:, None] * self.speed, self.length, out=arc)
        arc += self.offset
        out[:, :, 0] = np.interp(arc, self.knots, self.x)
        out[:, :, 1] = np.interp(arc, self.knots, self.y)

    def velocities(self, time: float, positions: np.ndarray) -> np.ndarray:
        unfolded = time * self.speed
        arc = np.empty_like(unfolded)
        fold(unfolded, self.length, out=arc)
        arc += self.offset
        sign = fold_sign(unfolded, self.length)
        # Segment containing the point (the one it is about to traverse in its direction).
        idx = np.where(
            sign > 0,
            np.searchsorted(self.knots, arc, side="right"),
            np.searchsorted(self.knots, arc, side="left"),
        )
        idx = np.clip(idx, 1, len(self.knots) - 1)
        dx = self.x[idx] - self.x[idx - 1]
        dy = self.y[idx] - self.y[idx - 1]
        norm = np.hypot(dx, dy)
        norm[norm == 0.0] = np.inf
        return (self.speed * sign / norm)[:, None] * np.column_stack((dx, dy))


@dataclass(frozen=True)
class Waypoints(Motion):
    """Back and forth along the polyline ``position -> points[0] -> ... -> points[-1]``.

    The centre moves at ``speed`` [m/s] (in ``(0, 5]``) and reverses at both ends; ``points`` has
    at least one entry and the polyline has non-zero length.

    File form: ``{type: waypoints, points: [[x, y], ...], speed}``.
    """

    name: ClassVar[str] = "waypoints"
    stepper_class: ClassVar[type[MotionStepper]] = _WaypointStepper
    points: tuple[Vec2, ...]
    speed: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", check_points("Waypoints", "points", self.points, 1))
        object.__setattr__(self, "speed", check_positive_speed("Waypoints", "speed", self.speed))

    def check_fits(self, owner: str, obstacle: Obstacle) -> None:
        path = (obstacle.position, *self.points)
        if all(p == path[0] for p in path):
            raise ValueError(f"{owner}: Waypoints path has zero length (all points equal)")

    def centre_speed(self, obstacle: Obstacle) -> float:
        return self.speed

    def swept_area(self, obstacle: Obstacle) -> tuple[Piece, ...]:
        """Capsules of the body's bounding radius along the polyline."""
        radius = bounding_radius(obstacle.shape)
        path = [tuple(obstacle.position), *(tuple(p) for p in self.points)]
        return tuple(Capsule(a, b, radius) for a, b in itertools.pairwise(path))  # type: ignore[arg-type]


# ---------------------------------------------------------------- orbit
class _OrbitStepper(MotionStepper):
    def __init__(self, obstacles: Sequence[Obstacle], dt: float, rng: np.random.Generator) -> None:
        self.centre = np.array([o.motion.center for o in obstacles], dtype=float)  # type: ignore[union-attr]
        rel = np.array([o.position for o in obstacles], dtype=float) - self.centre
        self.radius = np.hypot(rel[:, 0], rel[:, 1])
        self.phase = np.arctan2(rel[:, 1], rel[:, 0])
        self.rate = np.array([o.motion.angular_speed for o in obstacles], dtype=float)  # type: ignore[union-attr]

    def fill(self, times: np.ndarray, rng: np.random.Generator, out: np.ndarray) -> None:
        phase = self.phase + times[:, None] * self.rate
        out[:, :, 0] = self.centre[:, 0] + self.radius * np.cos(phase)
        out[:, :, 1] = self.centre[:, 1] + self.radius * np.sin(phase)

    def velocities(self, time: float, positions: np.ndarray) -> np.ndarray:
        rel = positions - self.centre
        return np.column_stack((-self.rate * rel[:, 1], self.rate * rel[:, 0]))


@dataclass(frozen=True)
class Orbit(Motion):
    """Circular orbit of the centre about ``center`` at ``angular_speed`` [rad/s] (non-zero;
    negative is clockwise).

    The radius is the distance from ``center`` to the obstacle's initial position (> 0);
    the linear speed ``|angular_speed| * radius`` must be at most
    :data:`~zcbf_gym.envs.motion_base.MAX_OBSTACLE_SPEED`; the body keeps its orientation
    (it translates, it does not spin).

    File form: ``{type: orbit, center: [x, y], angular_speed}``.
    """

    name: ClassVar[str] = "orbit"
    stepper_class: ClassVar[type[MotionStepper]] = _OrbitStepper
    center: Vec2
    angular_speed: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", check_reals("Orbit", "center", self.center, 2))
        angular_speed = check_real("Orbit", "angular_speed", self.angular_speed)
        if angular_speed == 0.0:
            raise ValueError("Orbit.angular_speed must be non-zero")
        object.__setattr__(self, "angular_speed", angular_speed)

    def radius(self, obstacle: Obstacle) -> float:
        """Orbit radius [m]: the distance from ``center`` to the obstacle's initial position."""
        return math.dist(obstacle.position, self.center)

    def check_fits(self, owner: str, obstacle: Obstacle) -> None:
        radius = math.dist(self.center, obstacle.position)
        if radius == 0.0:
            raise ValueError(f"{owner}: Orbit radius is zero (position equals center)")
        check_speed(
            owner, "motion speed (|angular_speed| * radius)", abs(self.angular_speed) * radius
        )

    def centre_speed(self, obstacle: Obstacle) -> float:
        return abs(self.angular_speed) * math.dist(self.center, obstacle.position)

    def swept_area(self, obstacle: Obstacle) -> tuple[Piece, ...]:
        """:data:`ORBIT_CHORDS` chord capsules through the orbit path, of radius the body's
        bounding radius plus the chord sagitta."""
        cx, cy = (float(v) for v in self.center)
        px, py = (float(v) for v in obstacle.position)
        orbit_radius = math.hypot(px - cx, py - cy)
        body_radius = bounding_radius(obstacle.shape)
        if orbit_radius == 0.0:
            return (Capsule((cx, cy), (cx, cy), body_radius),)
        start = math.atan2(py - cy, px - cx)
        step = 2.0 * math.pi / ORBIT_CHORDS
        sagitta = orbit_radius * (1.0 - math.cos(0.5 * step))
        ring = [
            (
                cx + orbit_radius * math.cos(start + k * step),
                cy + orbit_radius * math.sin(start + k * step),
            )
            for k in range(ORBIT_CHORDS + 1)
        ]
        return tuple(Capsule(a, b, body_radius + sagitta) for a, b in itertools.pairwise(ring))

    def _sagitta(self, obstacle: Obstacle) -> float:
        # The chords lie within s inside the circle, so the capsules (radius rho + s) lie
        # within rho + 2 s of it.
        return self.radius(obstacle) * (1.0 - math.cos(math.pi / ORBIT_CHORDS))

    def swept_bounds(self, obstacle: Obstacle) -> Bounds:
        """Around the annulus of :meth:`distance_bounds` (a little loose)."""
        cx, cy = self.center
        rho = bounding_radius(obstacle.shape)
        outer = self.radius(obstacle) + rho + 2.0 * self._sagitta(obstacle)
        return (cx - outer, cy - outer), (cx + outer, cy + outer)

    def distance_bounds(
        self, obstacle: Obstacle, x: np.ndarray, y: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The chord capsules lie between the annuli of half-width ``rho`` and ``rho + 2 s``
        about the orbit circle (``rho`` the body's bounding radius, ``s`` the chord
        sagitta): the distances to those bound the distance to them (one annulus instead
        of :data:`ORBIT_CHORDS` capsules)."""
        cx, cy = self.center
        rho = bounding_radius(obstacle.shape)
        off_circle = np.abs(np.hypot(x - cx, y - cy) - self.radius(obstacle))
        lower = np.maximum(off_circle - rho - 2.0 * self._sagitta(obstacle), 0.0)
        return lower, np.maximum(off_circle - rho, 0.0)
