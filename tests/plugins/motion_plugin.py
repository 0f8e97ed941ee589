"""A motion kind from outside the package: a figure-eight (Lissajous 1:2) path.

Importing this module registers it as ``figure_eight``, with nothing in ``zcbf_gym``
changed: scenario files can then say ``motion: {type: figure_eight, amplitude: [ax, ay],
period: T}``. The obstacle's initial position is the crossing point of the eight:

    p(t) = p0 + (ax sin(w t), ay sin(2 w t)),  w = 2 pi / T,

so the centre stays in the rectangle ``p0 +- (ax, ay)`` and the body in that rectangle
grown by the body's half extents (its swept area). The fastest centre speed is
``w sqrt(ax^2 + 4 ay^2)`` (at the crossing), which must not exceed the package's
``MAX_OBSTACLE_SPEED``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from zcbf_gym.common.validation import check_real, check_reals
from zcbf_gym.envs.motion_base import Motion, MotionStepper, check_speed
from zcbf_gym.envs.motion_registry import register_motion
from zcbf_gym.envs.scenario import Obstacle, body_half_extents
from zcbf_gym.envs.swept_area import Piece, Rectangle


class FigureEightStepper(MotionStepper):
    """All figure-eights at once: one ``sin`` per axis over the whole block."""

    def __init__(self, obstacles: Sequence[Obstacle], dt: float, rng: np.random.Generator) -> None:
        self.origin = np.array([o.position for o in obstacles], dtype=float)
        self.amplitude = np.array([o.motion.amplitude for o in obstacles], dtype=float)
        self.rate = np.array([2.0 * math.pi / o.motion.period for o in obstacles])

    def fill(self, times: np.ndarray, rng: np.random.Generator, out: np.ndarray) -> None:
        phase = times[:, None] * self.rate  # (size, n)
        out[:, :, 0] = self.origin[:, 0] + self.amplitude[:, 0] * np.sin(phase)
        out[:, :, 1] = self.origin[:, 1] + self.amplitude[:, 1] * np.sin(2.0 * phase)

    def velocities(self, time: float, positions: np.ndarray) -> np.ndarray:
        phase = time * self.rate
        return np.column_stack(
            (
                self.amplitude[:, 0] * self.rate * np.cos(phase),
                2.0 * self.amplitude[:, 1] * self.rate * np.cos(2.0 * phase),
            )
        )


@register_motion
@dataclass(frozen=True)
class FigureEight(Motion):
    """Figure-eight of half widths ``amplitude = (ax, ay)`` [m] (both > 0) once per
    ``period`` [s] (> 0)."""

    name: ClassVar[str] = "figure_eight"
    stepper_class: ClassVar[type[MotionStepper]] = FigureEightStepper
    amplitude: tuple[float, float]
    period: float

    def __post_init__(self) -> None:
        amplitude = check_reals("FigureEight", "amplitude", self.amplitude, 2, low=0.0,
                                low_inclusive=False)  # fmt: skip
        period = check_real("FigureEight", "period", self.period, low=0.0, low_inclusive=False)
        object.__setattr__(self, "amplitude", amplitude)
        object.__setattr__(self, "period", period)
        check_speed("FigureEight", "amplitude / period (top speed)", self.top_speed)

    @property
    def top_speed(self) -> float:
        """Fastest centre speed [m/s]."""
        ax, ay = self.amplitude
        return 2.0 * math.pi / self.period * math.hypot(ax, 2.0 * ay)

    def centre_speed(self, obstacle: Obstacle) -> float:
        return self.top_speed

    def swept_area(self, obstacle: Obstacle) -> tuple[Piece, ...]:
        (px, py), (ax, ay) = obstacle.position, self.amplitude
        hx, hy = body_half_extents(obstacle.shape, obstacle.angle)
        return (Rectangle(px - ax - hx, py - ay - hy, px + ax + hx, py + ay + hy),)
