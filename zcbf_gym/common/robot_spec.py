"""Unicycle robot description: footprint, input limits and exact kinematics."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from zcbf_gym.common.validation import check_real, check_reals, check_sequence, check_str

SPEC_LIMITS: dict[str, float] = {"radius": 2.0, "v_max": 10.0, "w_max": 20.0}
"""Upper bounds of :class:`RobotSpec`'s radius [m], v_max [m/s] and w_max [rad/s]."""


@dataclass(frozen=True)
class RobotSpec:
    """A differential-drive (unicycle) robot, x' = v cos th, y' = v sin th, th' = w.

    The input set is ``U = {u = (v, w) : A u <= b}``: the box
    ``v_min <= v <= v_max``, ``|w| <= w_max`` plus optional extra half-planes
    ``extra_matrix u <= extra_bound`` (for example a combined wheel-speed limit). ``u = 0`` must be
    in ``U`` so that braking is always admissible.

    The upper bounds (:data:`SPEC_LIMITS`) are generous for the ground robots this package
    simulates (a TurtleBot3 has 0.1-0.2 m, 0.22-0.26 m/s, 1.8-2.8 rad/s): they refuse
    typos such as ``v_max=1e6``, which would make the simulator and the filter's
    time-to-collision reasoning meaningless, not unusual robots.

    Args:
        name: preset or user name.
        radius: radius of the disc that covers the footprint [m], in ``(0, 2]``.
        v_max: largest forward speed [m/s], in ``(0, 10]``.
        w_max: largest turn rate magnitude [rad/s], in ``(0, 20]``.
        v_min: smallest (most negative) speed [m/s], in ``[-v_max, 0]``; defaults to
            ``-v_max`` (the TurtleBot3 drives backwards as fast as forwards).
        extra_matrix: extra constraint rows, shape ``(k, 2)``.
        extra_bound: right-hand sides of the extra rows, shape ``(k,)``, all >= 0.
    """

    name: str
    radius: float
    v_max: float
    w_max: float
    v_min: float | None = None
    extra_matrix: tuple[tuple[float, float], ...] = field(default=())
    extra_bound: tuple[float, ...] = field(default=())

    def __post_init__(self) -> None:
        check_str("RobotSpec", "name", self.name)
        for name, upper in SPEC_LIMITS.items():
            value = check_real(
                "RobotSpec", name, getattr(self, name), low=0.0, high=upper, low_inclusive=False
            )
            object.__setattr__(self, name, value)
        v_min = -self.v_max if self.v_min is None else self.v_min
        v_min = check_real("RobotSpec", "v_min", v_min, low=-self.v_max, high=0.0)
        object.__setattr__(self, "v_min", v_min)
        rows = check_sequence("RobotSpec", "extra_matrix", self.extra_matrix)
        bounds = check_sequence("RobotSpec", "extra_bound", self.extra_bound)
        if len(rows) != len(bounds):
            raise ValueError("RobotSpec.extra_matrix and extra_bound need equal row counts")
        matrix = tuple(
            check_reals("RobotSpec", f"extra_matrix[{i}]", row, 2)  # (v, w)
            for i, row in enumerate(rows)
        )
        # u = 0 must be in U, so that braking is always admissible.
        bound = tuple(
            check_real("RobotSpec", f"extra_bound[{i}]", b, low=0.0) for i, b in enumerate(bounds)
        )
        object.__setattr__(self, "extra_matrix", matrix)
        object.__setattr__(self, "extra_bound", bound)

    @property
    def input_set(self) -> tuple[np.ndarray, np.ndarray]:
        """``(A, b)`` of the input set ``A u <= b``, box rows first."""
        A = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
        b = np.array([self.v_max, -float(self.v_min), self.w_max, self.w_max])
        if self.extra_matrix:
            A = np.vstack((A, np.asarray(self.extra_matrix, dtype=float)))
            b = np.concatenate((b, np.asarray(self.extra_bound, dtype=float)))
        return A, b

    @property
    def u_low(self) -> np.ndarray:
        """Lower corner of the input box ``(v_min, -w_max)``."""
        return np.array([float(self.v_min), -self.w_max])

    @property
    def u_high(self) -> np.ndarray:
        """Upper corner of the input box ``(v_max, w_max)``."""
        return np.array([self.v_max, self.w_max])

    def action_to_input(self, action: np.ndarray) -> np.ndarray:
        """Map a normalized action in ``[-1, 1]^2`` linearly onto the input box.

        ``-1 -> (v_min, -w_max)`` and ``+1 -> (v_max, w_max)``; values outside [-1, 1]
        are clipped. Extra half-planes are then enforced by scaling ``u`` toward 0 (which
        is in ``U``) just enough to satisfy them.
        """
        # Python floats, not numpy: this runs every env step and is 5x cheaper for a 2-vector.
        a_v, a_w = np.asarray(action, dtype=np.float64).tolist()
        a_v, a_w = min(1.0, max(-1.0, a_v)), min(1.0, max(-1.0, a_w))
        v_min = float(self.v_min)
        u = np.array(
            (
                v_min + 0.5 * (a_v + 1.0) * (self.v_max - v_min),
                -self.w_max + 0.5 * (a_w + 1.0) * (2.0 * self.w_max),
            )
        )
        return self.scale_into_input_set(u)

    def input_to_action(self, u: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`action_to_input` on the box (float64, clipped to [-1, 1])."""
        u = np.asarray(u, dtype=np.float64)
        if u.shape == (2,):  # one input (every wrapped env step): Python floats, 6x cheaper
            v_min, (v, w) = float(self.v_min), u.tolist()
            a_v = 2.0 * (v - v_min) / (self.v_max - v_min) - 1.0
            a_w = 2.0 * (w + self.w_max) / (self.w_max + self.w_max) - 1.0
            return np.array((min(1.0, max(-1.0, a_v)), min(1.0, max(-1.0, a_w))))
        a = 2.0 * (u - self.u_low) / (self.u_high - self.u_low) - 1.0
        return np.clip(a, -1.0, 1.0)

    def scale_into_input_set(self, u: np.ndarray) -> np.ndarray:
        """Shrink a box-feasible ``u`` toward 0 until the extra half-planes hold."""
        if not self.extra_matrix:
            return u
        A = np.asarray(self.extra_matrix, dtype=float)
        b = np.asarray(self.extra_bound, dtype=float)
        load = A @ u
        with np.errstate(divide="ignore", invalid="ignore"):
            ratios = np.where(load > b, b / load, 1.0)
        return u * float(min(1.0, ratios.min()))


def unicycle_arc(
    x: float, y: float, theta: float, v: float, w: float, dt: float
) -> tuple[float, float, float]:
    """Exact unicycle motion over ``dt`` [s] with constant ``v`` [m/s] and ``w`` [rad/s].

    The robot follows a circular arc (a straight line when ``w`` is ~0); the small-``w``
    branch uses the Taylor limit so the result is continuous in ``w``. Python floats in
    and out: this runs every physics substep and in MPC start guesses, where numpy on
    scalars costs several times more than ``math``.
    """
    dtheta = w * dt
    if abs(dtheta) < 1e-9:
        # sin(dth)/dth and (1 - cos dth)/dth to second order: continuous at w = 0.
        forward = v * dt * (1.0 - dtheta * dtheta / 6.0)
        lateral = v * dt * (dtheta / 2.0)
    else:
        forward = v / w * math.sin(dtheta)
        # 2 sin^2(x/2) rather than 1 - cos(x): no cancellation for small turns.
        lateral = v / w * 2.0 * math.sin(0.5 * dtheta) ** 2
    c, s = math.cos(theta), math.sin(theta)
    return x + forward * c - lateral * s, y + forward * s + lateral * c, theta + dtheta


def unicycle_step(pose: np.ndarray, v: float, w: float, dt: float) -> np.ndarray:
    """:func:`unicycle_arc` from a pose array ``(x, y, theta)``; returns a new array."""
    x, y, theta = (float(value) for value in pose)
    return np.array(unicycle_arc(x, y, theta, float(v), float(w), float(dt)))


TURTLEBOT3_BURGER = RobotSpec(name="turtlebot3_burger", radius=0.105, v_max=0.22, w_max=2.84)
# Waffle: 0.26 m/s, 1.82 rad/s (ROBOTIS e-Manual); footprint 281 x 306 mm -> circumradius.
TURTLEBOT3_WAFFLE = RobotSpec(name="turtlebot3_waffle", radius=0.208, v_max=0.26, w_max=1.82)
# A faster indoor base of the Kobuki / Jackal class (Kobuki: 0.7 m/s, 3.1 rad/s, 0.177 m
# radius; Jackal: 2.0 m/s): ~1 m/s, where scan skew and odometry drift start to matter.
FAST_DIFF_DRIVE = RobotSpec(name="fast_diff_drive", radius=0.2, v_max=1.0, w_max=2.0)

ROBOT_PRESETS: dict[str, RobotSpec] = {
    spec.name: spec for spec in (TURTLEBOT3_BURGER, TURTLEBOT3_WAFFLE, FAST_DIFF_DRIVE)
}
