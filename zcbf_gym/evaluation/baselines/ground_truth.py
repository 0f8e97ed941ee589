"""MPC-Base's "perception": the TRUE obstacles as ellipses (full prior knowledge).

The paper's MPC-Base baseline is the D-CBF MPC given every obstacle exactly. Here it is the
filter's ``mpc-all`` variant with this object injected in place of the LiDAR perception:
each step it reads :meth:`NavigationEnv.ground_truth` (evaluation-only data; no other method
sees it) and reports every obstacle as a static or moving "track":

- circle -> ``a = b = r`` (exact);
- box ``w x h`` -> its minimum-area enclosing ellipse, semi-axes ``(w, h) / sqrt(2)`` along
  the box axes (the analytic answer for a rectangle);
- convex polygon -> the minimum bounding ellipse of its vertices
  (:func:`zcbf_gym.perception.ellipse.minimum_bounding_ellipse`), inflated so that every
  vertex is inside despite the solver's tolerance;
- moving obstacles -> predicted at their true current velocity over the horizon (constant
  velocity: exact for bounces and waypoints between turns, first-order for orbits).

Arena walls are obstacles too. Each wall is one huge ellipse outside the arena whose
boundary runs along the wall: semi-axes ``WALL_LENGTH_SCALE * length`` along the wall and
``WALL_DEPTH`` across it, centred ``WALL_DEPTH`` behind the wall line. Over the arena the
boundary deviates from the wall line by ``b x^2 / (2 a^2)`` (< 0.3 mm at the ends of a
wall), and the radial barrier's ray from the far-away centre is within ``atan(L / 2 b)``
(1.4 deg for a 10 m wall) of the wall normal, so ``h`` over-estimates the wall clearance by
``1 / cos`` of that, < 0.1 %. Four slots instead of a
chain of small ellipses along every wall keeps the MPC's slot count at ``n + 4``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from zcbf_gym.perception.ellipse import minimum_bounding_ellipse
from zcbf_gym.perception.types import PerceptionResult

#: Wall ellipse semi-axis across the wall [m] (also how far behind the wall its centre is).
WALL_DEPTH = 200.0
#: Wall ellipse semi-axis along the wall, as a multiple of the wall's length.
WALL_LENGTH_SCALE = 300.0
NUM_WALLS = 4
_ENCLOSURE_SLACK = 1e-9


def box_ellipse(width: float, height: float) -> tuple[float, float]:
    """Semi-axes ``(a, b)`` [m] of the minimum-area ellipse enclosing a ``width x height`` box.

    Among ellipses through the four corners (aligned with the box by symmetry),
    ``(w/2)^2/a^2 + (h/2)^2/b^2 = 1`` with minimal ``a b`` gives ``a = w/sqrt(2)``,
    ``b = h/sqrt(2)``.
    """
    return width / np.sqrt(2.0), height / np.sqrt(2.0)


def polygon_ellipse(vertices: np.ndarray) -> np.ndarray:
    """Enclosing ellipse ``[x_c, y_c, a, b, theta]`` of a convex polygon's ``(k, 2)`` vertices.

    The minimum bounding ellipse is solved to a tolerance; the semi-axes are then scaled by
    the largest ``sqrt(q)`` of a vertex's quadratic form value ``q`` so all vertices lie
    inside (``q <= 1``), as a barrier for a known obstacle must not cut any corner.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    ellipse = minimum_bounding_ellipse(vertices)
    local = _to_ellipse_frame(vertices, ellipse)
    worst = float(np.max((local[:, 0] / ellipse[2]) ** 2 + (local[:, 1] / ellipse[3]) ** 2))
    if worst > 1.0:
        ellipse[2:4] *= np.sqrt(worst) + _ENCLOSURE_SLACK
    return ellipse


def _to_ellipse_frame(points: np.ndarray, ellipse: np.ndarray) -> np.ndarray:
    c, s = np.cos(ellipse[4]), np.sin(ellipse[4])
    d = points - ellipse[:2]
    return np.column_stack((c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]))


def wall_ellipses(bounds: tuple[float, float, float, float]) -> np.ndarray:
    """The four walls of an arena ``(x_min, y_min, x_max, y_max)`` as ``(4, 5)`` ellipses."""
    x_min, y_min, x_max, y_max = (float(v) for v in bounds)
    width, height = x_max - x_min, y_max - y_min
    x_mid, y_mid = 0.5 * (x_min + x_max), 0.5 * (y_min + y_max)
    along_x, along_y = WALL_LENGTH_SCALE * width, WALL_LENGTH_SCALE * height
    return np.array(
        [
            [x_mid, y_min - WALL_DEPTH, along_x, WALL_DEPTH, 0.0],  # bottom
            [x_mid, y_max + WALL_DEPTH, along_x, WALL_DEPTH, 0.0],  # top
            [x_min - WALL_DEPTH, y_mid, along_y, WALL_DEPTH, 0.5 * np.pi],  # left
            [x_max + WALL_DEPTH, y_mid, along_y, WALL_DEPTH, 0.5 * np.pi],  # right
        ]
    )


def body_ellipses(scenario: Any) -> np.ndarray:
    """``(n, 5)`` enclosing ellipses of the scenario's obstacles in their BODY frames.

    Row ``i`` is ``[x_c, y_c, a, b, theta]`` relative to obstacle ``i``'s position and angle
    (centre offset zero except for polygons), solved once per scenario.
    """
    from zcbf_gym.envs.scenario import Box, Circle, Polygon

    rows = np.zeros((len(scenario.obstacles), 5))
    for i, obstacle in enumerate(scenario.obstacles):
        shape = obstacle.shape
        if isinstance(shape, Circle):
            rows[i, 2:4] = shape.radius
        elif isinstance(shape, Box):
            rows[i, 2:4] = box_ellipse(shape.width, shape.height)
        elif isinstance(shape, Polygon):
            rows[i] = polygon_ellipse(np.asarray(shape.vertices, dtype=np.float64))
        else:  # pragma: no cover - Scenario validates the shape types
            raise TypeError(f"unknown obstacle shape {shape!r}")
    return rows


def place_ellipses(body: np.ndarray, positions: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """World ellipses of body-frame ellipses ``(n, 5)`` at ``positions (n, 2)``, ``angles (n,)``."""
    c, s = np.cos(angles), np.sin(angles)
    world = body.copy()
    world[:, 0] = positions[:, 0] + c * body[:, 0] - s * body[:, 1]
    world[:, 1] = positions[:, 1] + s * body[:, 0] + c * body[:, 1]
    world[:, 4] = body[:, 4] + angles
    return world


class GroundTruthPerception:
    """A drop-in for ``LocalPerception`` that reports the true obstacles and walls.

    ``update`` ignores the scan and reads ``env.unwrapped.ground_truth()``; obstacles keep
    their index as track id (walls follow), moving ones are flagged dynamic with their true
    velocity. ``predict`` extrapolates at that velocity. Enclosing ellipses are solved once
    per scenario in the body frames and moved rigidly with the true poses.

    Args:
        env: the navigation env (any wrapper depth); read at every ``update``.
    """

    def __init__(self, env: Any) -> None:
        self._base = env.unwrapped
        self._last: PerceptionResult | None = None
        self._body: np.ndarray | None = None
        self._scenario: Any = None

    def reset(self) -> None:
        self._last = None
        self._body, self._scenario = None, None

    def update(self, scan: Any, pose: np.ndarray, time: float) -> PerceptionResult:
        """The true obstacles and the walls at ``time`` (``scan`` and ``pose`` are unused)."""
        base = self._base
        truth = base.ground_truth()
        if self._scenario is not base.scenario:
            self._scenario, self._body = base.scenario, body_ellipses(base.scenario)
        assert self._body is not None
        placed = place_ellipses(self._body, truth["obstacle_positions"], truth["obstacle_angles"])
        ellipses = np.vstack((placed, wall_ellipses(base.scenario.arena.bounds)))
        n = len(ellipses)
        n_obstacles = n - NUM_WALLS
        moving = np.zeros(n, dtype=bool)
        moving[:n_obstacles] = truth["obstacle_is_moving"]
        velocities = np.zeros((n, 2))
        velocities[:n_obstacles] = np.where(moving[:n_obstacles, None],
                                            truth["obstacle_velocities"], 0.0)  # fmt: skip
        axes = ellipses[:, 2:4]
        swap = axes[:, 0] < axes[:, 1]  # PerceptionResult wants a >= b
        ellipses[swap, 2:4] = axes[swap, ::-1]
        ellipses[swap, 4] += 0.5 * np.pi
        self._last = PerceptionResult(
            ids=np.arange(n, dtype=np.int64),
            centers=ellipses[:, :2].copy(),
            semi_axes=ellipses[:, 2:4].copy(),
            angles=np.mod(ellipses[:, 4] + 0.5 * np.pi, np.pi) - 0.5 * np.pi,
            is_dynamic=moving,
            velocities=velocities,
            accelerations=np.zeros((n, 2)),
            covariances=np.zeros((n, 9, 9)),
            ages=np.zeros(n, dtype=np.int64),
            missed=np.zeros(n, dtype=np.int64),
            points=np.zeros((0, 2)),
            labels=np.zeros(0, dtype=np.int64),
            time=float(time),
        )
        return self._last

    def predict(self, steps: int, dt: float | None = None) -> np.ndarray:
        """``(n, steps, 5)`` ellipses at ``k dt``, k = 1..steps, at the true velocities."""
        last = self._last
        if last is None:
            return np.zeros((0, steps, 5))
        step = float(dt) if dt is not None else self._base.control_period
        out = np.repeat(last.ellipses[:, None, :], steps, axis=1)
        k = step * np.arange(1, steps + 1)
        out[:, :, :2] += last.velocities[:, None, :] * k[None, :, None]
        return out
