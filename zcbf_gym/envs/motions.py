"""Trajectories of the moving obstacles, vectorized over obstacles and substeps.

Every moving obstacle translates (it never spins) along a path that keeps its body inside
its swept area (:meth:`zcbf_gym.envs.motion_base.Motion.swept_area`). The paths themselves
belong to the motion kinds (:mod:`zcbf_gym.envs.motion_registry`): each kind's
:class:`~zcbf_gym.envs.motion_base.MotionStepper` computes all its obstacles at once;
:class:`ObstacleMotions` groups the obstacles by kind, in registration order, and runs the
steppers over blocks of substeps. The built-in paths are in
:mod:`zcbf_gym.envs.region_motions` (Bounce, RandomWalk) and
:mod:`zcbf_gym.envs.path_motions` (Waypoints, Orbit).

The deterministic motions are closed-form in the integer substep count, so they never
drift and ``same seed -> same trajectory`` holds bit for bit. Only RandomWalk (of the
built-ins) draws from the generators: its initial heading at construction and one normal
per substep. Positions are exact at substep instants; between them the world moves bodies
in straight lines (a chord of the path).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from zcbf_gym.envs.motion_base import fold
from zcbf_gym.envs.motion_registry import is_registered, motion_kinds
from zcbf_gym.envs.shapes import body_extents

if TYPE_CHECKING:
    from zcbf_gym.envs.scenario import Obstacle

__all__ = ["ObstacleMotions", "body_extents", "fold"]


class ObstacleMotions:
    """All moving obstacles of a scenario, advanced together in fixed substeps.

    Args:
        obstacles: the scenario's obstacles; static ones are skipped.
        dt: physics substep [s], > 0.
        rng: generator for randomness drawn at the start (the random walks' headings).

    Attributes:
        order: indices into ``obstacles`` of the moving obstacles, grouped by motion kind in
            registration order (:func:`~zcbf_gym.envs.motion_registry.motion_kinds`); rows
            of every array below follow this order.
        positions: current centres ``(n, 2)`` [m] (read-only view, updated in place).
        substep: number of substeps committed so far.
    """

    def __init__(self, obstacles: Sequence[Obstacle], dt: float, rng: np.random.Generator) -> None:
        if not math.isfinite(dt) or dt <= 0.0:
            raise ValueError(f"ObstacleMotions.dt must be finite and > 0, got {dt}")
        self.dt = float(dt)
        groups = [
            [i for i, o in enumerate(obstacles) if type(o.motion) is kind]
            for kind in motion_kinds()
        ]
        self.order = np.array([i for g in groups for i in g], dtype=np.intp)
        unknown = [
            o.motion for o in obstacles if o.motion is not None and not is_registered(o.motion)
        ]
        if unknown:
            # Only a kind replaced after its obstacles were built gets here.
            raise ValueError(f"ObstacleMotions: motion of an unregistered kind {unknown[0]!r}")
        bounds = np.cumsum([0, *(len(g) for g in groups)])
        self._moving = [obstacles[i] for i in self.order]
        self.substep = 0
        n = len(self._moving)
        self._positions = np.array([o.position for o in self._moving], dtype=np.float64)
        self._positions = self._positions.reshape(n, 2)
        self.positions = self._positions.view()
        self.positions.flags.writeable = False
        # One stepper per kind present, in registration order (the order they draw from
        # the generators).
        self._steppers = [
            (slice(int(a), int(b)), kind.stepper(self._moving[a:b], self.dt, rng))
            for kind, (a, b) in zip(motion_kinds(), itertools.pairwise(bounds), strict=True)
            if b > a
        ]
        self.block = 64
        """Substeps computed ahead per block (see :meth:`advance`)."""
        self._block = np.empty((0, n, 2))
        self._block_size = 0
        self._cursor = 0

    @property
    def count(self) -> int:
        """Number of moving obstacles."""
        return len(self._moving)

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
        for _, stepper in self._steppers:
            stepper.commit(count)

    def _fill(self, size: int, rng: np.random.Generator) -> None:
        """Compute the ``size`` substeps after the committed one into a fresh block."""
        block = np.empty((size + 1, self.count, 2))
        block[0] = self._positions
        steps = np.arange(self.substep + 1, self.substep + size + 1, dtype=np.float64)
        times = steps * self.dt
        for rows, stepper in self._steppers:
            stepper.fill(times, rng, block[1:, rows])
        self._block = block
        self._block_size = size
        self._cursor = 0

    def velocities(self) -> np.ndarray:
        """Instantaneous centre velocities ``(n, 2)`` [m/s] at the current substep (fresh)."""
        result = np.zeros((self.count, 2))
        t = self.substep * self.dt
        for rows, stepper in self._steppers:
            result[rows] = stepper.velocities(t, self._positions[rows])
        return result
