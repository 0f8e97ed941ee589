"""What an obstacle motion is: the :class:`Motion` base class and its :class:`MotionStepper`.

A motion kind is one frozen dataclass deriving from :class:`Motion`. The class owns

- its file name :attr:`Motion.name` (the ``type`` of its YAML/JSON mapping) and its
  parameters (the dataclass fields), checked in ``__post_init__`` with
  :mod:`zcbf_gym.common.validation` (``TypeError`` for the wrong kind, ``ValueError`` for
  a wrong value, naming ``"<Class>.<field>"``);
- :meth:`Motion.check_fits`, whether a body placed at the obstacle's pose fits it;
- :meth:`Motion.swept_area`, everywhere the body can ever be, as pymunk-free pieces
  (:mod:`zcbf_gym.envs.swept_area`), from which the overlap checks, the swept bounds and
  the free-space distances follow (override :meth:`Motion.swept_bounds` /
  :meth:`Motion.distance_bounds` for a faster or looser bound);
- :meth:`Motion.stepper`, its trajectories for all obstacles of the kind at once;
- :meth:`Motion.to_dict` / :meth:`Motion.from_dict`, its file form.

Register a kind with :func:`zcbf_gym.envs.motion_registry.register_motion`. Every moving
obstacle translates along its path (it never spins). Units: metres, seconds, radians.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from zcbf_gym.common.validation import check_real, check_reals
from zcbf_gym.envs.swept_area import Bounds, Piece, union_bounds, union_distance

if TYPE_CHECKING:
    from zcbf_gym.envs.scenario import Obstacle

MAX_OBSTACLE_SPEED = 5.0
"""Fastest a moving obstacle's centre may go [m/s]: a running person, 20 times the
TurtleBot3's top speed. Faster ones cross the LiDAR's range between two scans, so no
filter could react; such a value is a typo (say cm/s for m/s)."""


def check_speed(owner: str, name: str, value: float) -> float:
    """``value`` [m/s] if at most :data:`MAX_OBSTACLE_SPEED` in magnitude, else a ValueError."""
    if abs(value) > MAX_OBSTACLE_SPEED:
        raise ValueError(
            f"{owner}.{name} must be at most {MAX_OBSTACLE_SPEED} m/s in magnitude, got {value}"
        )
    return value


class MotionStepper:
    """Centre trajectories of all obstacles of one motion kind, vectorized over them.

    Built by :meth:`Motion.stepper` (by default ``stepper_class(obstacles, dt, rng)``) with
    the obstacles of the kind (in scenario order), the physics substep ``dt`` [s] and the
    generator for randomness drawn at construction.
    :class:`~zcbf_gym.envs.motions.ObstacleMotions` calls :meth:`fill` for a block of
    substeps at a time, so an implementation should compute the whole ``(size, n, 2)``
    block with array operations, not a Python loop over obstacles or substeps.
    """

    def __init__(self, obstacles: Sequence[Obstacle], dt: float, rng: np.random.Generator) -> None:
        raise NotImplementedError

    def fill(self, times: np.ndarray, rng: np.random.Generator, out: np.ndarray) -> None:
        """Write the centres [m] at the times ``times`` [s] ``(size,)`` (the substeps after the
        committed one, ``(substep + k) * dt`` for ``k = 1..size``) into ``out``
        ``(size, n, 2)``. A stateful stepper keeps this block's state until the next call.
        """
        raise NotImplementedError

    def commit(self, count: int) -> None:
        """The first ``count`` substeps of the last :meth:`fill` happened (default: no-op;
        a stateful stepper advances its state)."""

    def velocities(self, time: float, positions: np.ndarray) -> np.ndarray:
        """Instantaneous centre velocities ``(n, 2)`` [m/s] at ``time`` [s], the committed
        substep, where the centres are ``positions`` ``(n, 2)`` [m]."""
        raise NotImplementedError


class Motion:
    """Base class of the obstacle motion kinds (see the module docstring).

    Subclasses are frozen dataclasses and set the class attributes :attr:`name` and
    :attr:`stepper_class` (or override :meth:`stepper`), and implement :meth:`centre_speed`
    and :meth:`swept_area`.
    """

    name: ClassVar[str] = ""
    """File name of the kind: the ``type`` of its YAML/JSON mapping (e.g. ``"bounce"``)."""
    stepper_class: ClassVar[type[MotionStepper]]
    """The :class:`MotionStepper` that :meth:`stepper` builds."""

    # ------------------------------------------------------------ validation
    def check_fits(self, owner: str, obstacle: Obstacle) -> None:
        """Raise a ValueError starting with ``owner`` if the obstacle's body, at its initial
        pose, cannot follow this motion (default: every body fits)."""

    def check_arena(self, label: str, bounds: tuple[float, float, float, float]) -> None:
        """Raise a ValueError starting with ``label`` if a parameter of the motion leaves the
        arena ``(x_min, y_min, x_max, y_max)`` [m] (default: nothing to check; the swept
        area is checked against the arena for every motion)."""

    def centre_speed(self, obstacle: Obstacle) -> float:
        """Largest linear speed [m/s] of the obstacle's centre."""
        raise NotImplementedError

    # ------------------------------------------------------------ where it can be
    def swept_area(self, obstacle: Obstacle) -> tuple[Piece, ...]:
        """Pieces (world frame [m]) whose union holds the body at every instant."""
        raise NotImplementedError

    def swept_bounds(self, obstacle: Obstacle) -> Bounds:
        """``((x_min, y_min), (x_max, y_max))`` [m] around the swept area (default: of the
        :meth:`swept_area` pieces)."""
        return union_bounds(self.swept_area(obstacle))

    def distance_bounds(
        self, obstacle: Obstacle, x: np.ndarray, y: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds [m] on the distance from the points ``(x, y)``
        (broadcast) to the swept area, 0 inside. Default: the exact distance to the
        :meth:`swept_area` pieces, twice; the lower bound must never exceed the distance
        to the pymunk shapes of the pieces (the free-space grid relies on it)."""
        distance = union_distance(self.swept_area(obstacle), x, y)
        return distance, distance

    # ------------------------------------------------------------ trajectories
    @classmethod
    def stepper(
        cls, obstacles: Sequence[Obstacle], dt: float, rng: np.random.Generator
    ) -> MotionStepper:
        """The stepper of ``obstacles`` (all with a motion of this kind), substep ``dt`` [s];
        ``rng`` is the world's generator, for randomness drawn at the start."""
        return cls.stepper_class(obstacles, dt, rng)

    # ------------------------------------------------------------ file form
    def to_dict(self) -> dict[str, Any]:
        """Plain data (dict, list, float, str) of the file form: ``type`` then the fields."""
        out: dict[str, Any] = {"type": self.name}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            out[f.name] = plain(getattr(self, f.name))
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Motion:
        """The motion of the file form ``data`` (``type`` plus the field names).

        Raises:
            ValueError: for an unknown or missing key (the message lists the allowed
                ones), and whatever the constructor raises for a bad value.
            TypeError: from the constructor, for a value of the wrong kind.
        """
        fields = [f for f in dataclasses.fields(cls) if f.init]  # type: ignore[arg-type]
        required = [
            f.name
            for f in fields
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        ]
        check_keys(data, ["type", *(f.name for f in fields)], required)
        return cls(**{k: v for k, v in data.items() if k != "type"})


def check_keys(data: Mapping[str, Any], allowed: Sequence[str], required: Sequence[str]) -> None:
    """ValueError for a key of ``data`` not in ``allowed`` or a missing ``required`` one."""
    for key in data:
        if key not in allowed:
            raise ValueError(f"unknown key {key!r} (allowed: {', '.join(allowed)})")
    for key in required:
        if key not in data:
            raise ValueError(f"missing key {key!r}")


def plain(value: Any) -> Any:
    """Tuples (nested) as lists, for YAML/JSON."""
    if isinstance(value, tuple):
        return [plain(v) for v in value]
    return value


# ---------------------------------------------------------------- stepping helpers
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


def fold_sign(unfolded: np.ndarray, width: np.ndarray) -> np.ndarray:
    """+1 where the fold is on its way out (increasing), -1 on the way back."""
    safe = np.where(width > 0.0, width, 1.0)
    return np.where(np.mod(unfolded, 2.0 * safe) < safe, 1.0, -1.0)


# ---------------------------------------------------------------- parameter checks
def check_region(owner: str, name: str, value: object) -> tuple[float, float, float, float]:
    """``value`` = ``(x_min, y_min, x_max, y_max)`` [m], with ``x_min < x_max`` and
    ``y_min < y_max``."""
    x_min, y_min, x_max, y_max = check_reals(owner, name, value, 4)
    if not (x_min < x_max and y_min < y_max):
        raise ValueError(
            f"{owner}.{name} = (x_min, y_min, x_max, y_max) must have x_min < x_max and "
            f"y_min < y_max, got {(x_min, y_min, x_max, y_max)}"
        )
    return (x_min, y_min, x_max, y_max)


def check_positive_speed(owner: str, name: str, value: object) -> float:
    """``value`` [m/s] as a float in ``(0, MAX_OBSTACLE_SPEED]``."""
    speed = check_real(owner, name, value)
    if speed <= 0.0:
        raise ValueError(f"{owner}.{name} must be > 0, got {speed}")
    return check_speed(owner, name, speed)
