"""The motions that reflect off the edges of a region: :class:`Bounce` and :class:`RandomWalk`.

``region = (x_min, y_min, x_max, y_max)`` [m] bounds the obstacle's whole body: its exact
axis-aligned bounding box never leaves it, so the region itself is the swept area. Both
fold an unfolded straight or diffusing path into the region shrunk by the body's bounding
box (:func:`~zcbf_gym.envs.motion_base.fold`, a triangle wave), which is reflection:

- :class:`Bounce`: ``p(t) = fold(p0 + v t)``, closed-form in the integer substep count;
- :class:`RandomWalk`: the heading takes a Gaussian increment of standard deviation
  ``heading_noise * sqrt(dt)`` per substep and the centre moves straight at ``speed``
  within the substep; the heading diffusion is isotropic, so folding the unfolded walk is
  the same process as reflecting it. Its randomness comes from the env's generator (the
  initial headings at construction, one normal per walker and substep).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from zcbf_gym.common.validation import check_real, check_reals
from zcbf_gym.envs.motion_base import (
    Motion,
    MotionStepper,
    check_positive_speed,
    check_region,
    check_speed,
    fold,
    fold_sign,
)
from zcbf_gym.envs.shapes import body_extents, body_half_extents
from zcbf_gym.envs.swept_area import Piece, Rectangle

if TYPE_CHECKING:
    from zcbf_gym.envs.scenario import Obstacle

Region = tuple[float, float, float, float]


class RegionMotion(Motion):
    """A motion confined to ``region`` (its swept area); subclasses define the path."""

    region: Region
    speed: float  # [m/s] of the centre: a field or a property of the subclass

    def centre_speed(self, obstacle: Obstacle) -> float:
        return self.speed

    def check_fits(self, owner: str, obstacle: Obstacle) -> None:
        x, y = obstacle.position
        hx, hy = body_half_extents(obstacle.shape, obstacle.angle)
        rx0, ry0, rx1, ry1 = self.region
        kind = type(self).__name__
        if 2.0 * hx >= rx1 - rx0 or 2.0 * hy >= ry1 - ry0:
            raise ValueError(
                f"{owner}: body ({2 * hx:.3g} m x {2 * hy:.3g} m) does not fit its {kind} "
                f"region {self.region} with room to move"
            )
        if x - hx < rx0 or x + hx > rx1 or y - hy < ry0 or y + hy > ry1:
            raise ValueError(
                f"{owner}: body at {obstacle.position} is not inside its {kind} region "
                f"{self.region}"
            )

    def check_arena(self, label: str, bounds: Region) -> None:
        x0, y0, x1, y1 = self.region
        if x0 < bounds[0] or y0 < bounds[1] or x1 > bounds[2] or y1 > bounds[3]:
            raise ValueError(f"{label}: motion region {self.region} leaves the arena {bounds}")

    def swept_area(self, obstacle: Obstacle) -> tuple[Piece, ...]:
        return (Rectangle(*self.region),)


def reflecting_box(group: Sequence[Obstacle]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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


# ---------------------------------------------------------------- bounce
class _BounceStepper(MotionStepper):
    def __init__(self, obstacles: Sequence[Obstacle], dt: float, rng: np.random.Generator) -> None:
        self.lo, self.width, self.start = reflecting_box(obstacles)
        self.velocity = np.array([o.motion.velocity for o in obstacles], dtype=float)  # type: ignore[union-attr]

    def fill(self, times: np.ndarray, rng: np.random.Generator, out: np.ndarray) -> None:
        unfolded = self.start + times[:, None, None] * self.velocity
        fold(unfolded, self.width, out=out)
        out += self.lo

    def velocities(self, time: float, positions: np.ndarray) -> np.ndarray:
        unfolded = self.start + time * self.velocity
        return self.velocity * fold_sign(unfolded, self.width)


@dataclass(frozen=True)
class Bounce(RegionMotion):
    """Constant ``velocity`` [m/s] (non-zero, at most
    :data:`~zcbf_gym.envs.motion_base.MAX_OBSTACLE_SPEED` fast), reflecting off the edges
    of ``region`` (which bounds the whole body, see the module docstring).

    File form: ``{type: bounce, velocity: [vx, vy], region: [x_min, y_min, x_max, y_max]}``.
    """

    name: ClassVar[str] = "bounce"
    stepper_class: ClassVar[type[MotionStepper]] = _BounceStepper
    velocity: tuple[float, float]
    region: Region

    def __post_init__(self) -> None:
        velocity = check_reals("Bounce", "velocity", self.velocity, 2)
        if velocity == (0.0, 0.0):
            raise ValueError("Bounce.velocity must be non-zero (use motion=None for a static one)")
        check_speed("Bounce", "velocity", math.hypot(*velocity))
        object.__setattr__(self, "velocity", velocity)
        object.__setattr__(self, "region", check_region("Bounce", "region", self.region))

    @property
    def speed(self) -> float:
        return math.hypot(*self.velocity)


# ---------------------------------------------------------------- random walk
class _RandomWalkStepper(MotionStepper):
    """Keeps the heading and the unfolded position of every walker after each substep of
    the last block, so a partial commit continues from the right state."""

    def __init__(self, obstacles: Sequence[Obstacle], dt: float, rng: np.random.Generator) -> None:
        self.dt = dt
        self.lo, self.width, self.unfolded = reflecting_box(obstacles)
        self.speed = np.array([o.motion.speed for o in obstacles], dtype=float)  # type: ignore[union-attr]
        self.noise = np.array([o.motion.heading_noise for o in obstacles], dtype=float)  # type: ignore[union-attr]
        self.heading = rng.uniform(-math.pi, math.pi, size=len(obstacles))
        self._block_heading: np.ndarray | None = None
        self._block_unfolded = self.unfolded
        self._cursor = 0

    def _state(self) -> tuple[np.ndarray, np.ndarray]:
        """Heading [rad] and unfolded position of each walker at the committed substep."""
        if self._block_heading is not None:
            return self._block_heading[self._cursor], self._block_unfolded[self._cursor]
        return self.heading, self.unfolded

    def fill(self, times: np.ndarray, rng: np.random.Generator, out: np.ndarray) -> None:
        heading, unfolded = self._state()
        size, n = times.shape[0], heading.shape[0]
        increments = rng.standard_normal((size, n))
        increments *= self.noise * math.sqrt(self.dt)
        headings = np.empty((size + 1, n))
        headings[0] = heading
        np.cumsum(increments, axis=0, out=headings[1:])
        headings[1:] += heading
        stride = self.speed * self.dt
        paths = np.empty((size + 1, n, 2))
        # Keep the unfolded walk bounded: fold is periodic with period 2 * width.
        paths[0] = np.mod(unfolded, 2.0 * np.where(self.width > 0.0, self.width, 1.0))
        paths[1:, :, 0] = np.cos(headings[1:]) * stride
        paths[1:, :, 1] = np.sin(headings[1:]) * stride
        np.cumsum(paths, axis=0, out=paths)
        fold(paths[1:], self.width, out=out)
        out += self.lo
        self._block_heading = headings
        self._block_unfolded = paths
        self._cursor = 0

    def commit(self, count: int) -> None:
        self._cursor += count

    def velocities(self, time: float, positions: np.ndarray) -> np.ndarray:
        heading, unfolded = self._state()
        direction = np.column_stack((np.cos(heading), np.sin(heading)))
        return self.speed[:, None] * direction * fold_sign(unfolded, self.width)


@dataclass(frozen=True)
class RandomWalk(RegionMotion):
    """Bounded random walk: constant ``speed`` [m/s] (in ``(0, 5]``), heading diffusing with
    ``heading_noise`` [rad/sqrt(s)] (>= 0), reflecting off the edges of ``region`` (which
    bounds the whole body, as for :class:`Bounce`). Its randomness comes from the env's seed.

    File form: ``{type: random_walk, speed, region: [...], heading_noise}`` (``heading_noise``
    optional, default 1).
    """

    name: ClassVar[str] = "random_walk"
    stepper_class: ClassVar[type[MotionStepper]] = _RandomWalkStepper
    speed: float
    region: Region
    heading_noise: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "speed", check_positive_speed("RandomWalk", "speed", self.speed))
        object.__setattr__(self, "region", check_region("RandomWalk", "region", self.region))
        noise = check_real("RandomWalk", "heading_noise", self.heading_noise)
        if noise < 0.0:
            raise ValueError(f"RandomWalk.heading_noise must be >= 0, got {noise}")
        object.__setattr__(self, "heading_noise", noise)
