"""A planar 2-D LiDAR: a vectorized ray cast over the world, and a pymunk reference.

:class:`Lidar` intersects every beam with every candidate wall, polygon edge and circle in
one pass of numpy array operations on preallocated buffers (``out=`` everywhere: fresh
temporaries of this size made the cast ~3x slower through allocator churn).
:class:`PymunkLidar` produces the same scan with one ``Space.segment_query_first`` per
beam; it is the test oracle and the benchmark baseline (``scripts/benchmark_lidar.py``).

Beams start at the robot centre and ignore the robot's own disc. A sensor inside (or on)
an obstacle reads 0 on every beam, as pymunk's segment query reports such a hit at 0.
Readings follow ROS ``sensor_msgs/LaserScan``: ``+inf`` when nothing is hit within
``range_max``, ``-inf`` when the hit is closer than ``range_min``, ``NaN`` for a dropout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from zcbf_gym.common import LaserScan
from zcbf_gym.envs.world import OBSTACLE_FILTER, World

TWO_PI = 2.0 * math.pi
LIDAR_BACKENDS = ("vectorized", "pymunk")


@dataclass(frozen=True)
class LidarConfig:
    """Beam layout, range limits and noise of the simulated LiDAR (default: LDS-01).

    Beam ``i`` points at ``angle_min + i * angle_increment`` [rad] in the robot frame. A
    full circle (``fov = 2 pi``) spaces ``num_beams`` beams by ``fov / num_beams`` (no beam
    is repeated at ``2 pi``); a partial field of view puts the first and last beams on its
    edges, ``fov / (num_beams - 1)`` apart.

    Args:
        num_beams: beams per scan, >= 1.
        fov: angular field of view [rad], in ``(0, 2 pi]``.
        angle_min: angle of the first beam [rad]; default ``0.0`` for a full circle (the
            LDS-01 convention) and ``-fov / 2`` (``+fov / 2`` if ``clockwise``) otherwise.
        range_min: smallest valid range [m], >= 0; closer hits read ``-inf``.
        range_max: largest range [m], > ``range_min``; farther targets read ``+inf``.
        noise_std: standard deviation of additive Gaussian range noise [m], >= 0; noisy
            readings are clipped to ``[range_min, range_max]``.
        dropout_prob: probability in ``[0, 1]`` that a reading is replaced by ``NaN``.
        clockwise: scan clockwise (negative ``angle_increment``).
        backend: ``"vectorized"`` (numpy over all beams, the default) or ``"pymunk"`` (one
            ``segment_query_first`` per beam: the same scan, ~10x slower; for checks and
            benchmarks).
    """

    num_beams: int = 360
    fov: float = TWO_PI
    angle_min: float | None = None
    range_min: float = 0.12
    range_max: float = 3.5
    noise_std: float = 0.0
    dropout_prob: float = 0.0
    clockwise: bool = False
    backend: str = "vectorized"

    def __post_init__(self) -> None:
        if self.backend not in LIDAR_BACKENDS:
            raise ValueError(
                f"LidarConfig.backend must be one of {LIDAR_BACKENDS}, got {self.backend!r}"
            )
        if isinstance(self.num_beams, bool) or not isinstance(self.num_beams, (int, np.integer)):
            raise TypeError(f"LidarConfig.num_beams must be an int >= 1, got {self.num_beams!r}")
        if self.num_beams < 1:
            raise ValueError(f"LidarConfig.num_beams must be >= 1, got {self.num_beams}")
        for name in ("fov", "range_min", "range_max", "noise_std", "dropout_prob"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                raise TypeError(f"LidarConfig.{name} must be a real number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"LidarConfig.{name} must be finite, got {value}")
        if not 0.0 < self.fov <= TWO_PI + 1e-12:
            raise ValueError(f"LidarConfig.fov must be in (0, 2 pi] [rad], got {self.fov}")
        if self.range_min < 0.0:
            raise ValueError(f"LidarConfig.range_min must be >= 0 [m], got {self.range_min}")
        if self.range_max <= self.range_min:
            raise ValueError(
                f"LidarConfig.range_max must be > range_min ({self.range_min}) [m], "
                f"got {self.range_max}"
            )
        if self.noise_std < 0.0:
            raise ValueError(f"LidarConfig.noise_std must be >= 0 [m], got {self.noise_std}")
        if not 0.0 <= self.dropout_prob <= 1.0:
            raise ValueError(f"LidarConfig.dropout_prob must be in [0, 1], got {self.dropout_prob}")
        if not isinstance(self.clockwise, bool):
            raise TypeError(f"LidarConfig.clockwise must be a bool, got {self.clockwise!r}")
        if self.angle_min is None:
            default = (
                0.0 if self.full_circle else 0.5 * self.fov * (1.0 if self.clockwise else -1.0)
            )
            object.__setattr__(self, "angle_min", default)
        elif isinstance(self.angle_min, bool) or not math.isfinite(self.angle_min):
            raise ValueError(
                f"LidarConfig.angle_min must be a finite angle [rad], got {self.angle_min}"
            )
        object.__setattr__(self, "angle_min", float(self.angle_min))

    @property
    def full_circle(self) -> bool:
        """Whether the beams cover the whole circle."""
        return abs(self.fov - TWO_PI) <= 1e-12

    @property
    def angle_increment(self) -> float:
        """Angle between consecutive beams [rad] (negative when ``clockwise``)."""
        gaps = self.num_beams if self.full_circle or self.num_beams == 1 else self.num_beams - 1
        step = self.fov / gaps
        return -step if self.clockwise else step

    @property
    def angles(self) -> np.ndarray:
        """Beam angles in the robot frame ``(num_beams,)`` [rad]."""
        return self.angle_min + self.angle_increment * np.arange(self.num_beams)


class _ScanOutput:
    """Turns raw first-hit distances into a ROS-convention :class:`LaserScan`."""

    def __init__(self, config: LidarConfig, world: World) -> None:
        self.config = config
        self.world = world
        angles = config.angles
        self._cos, self._sin = np.cos(angles), np.sin(angles)
        n = config.num_beams
        self.dir_x, self.dir_y = np.empty(n), np.empty(n)
        self._tmp = np.empty(n)
        self._noise = np.empty(n)
        self._mask = np.empty(n, dtype=bool)

    def beam_directions(self, theta: float) -> tuple[np.ndarray, np.ndarray]:
        """World-frame unit beam directions for heading ``theta`` (into reused buffers)."""
        c, s = math.cos(theta), math.sin(theta)
        np.multiply(self._cos, c, out=self.dir_x)
        np.multiply(self._sin, s, out=self._tmp)
        self.dir_x -= self._tmp
        np.multiply(self._cos, s, out=self.dir_y)
        np.multiply(self._sin, c, out=self._tmp)
        self.dir_y += self._tmp
        return self.dir_x, self.dir_y

    def finish(self, ranges: np.ndarray, rng: np.random.Generator | None) -> LaserScan:
        """Apply the range limits, noise and dropout to first-hit distances ``ranges`` [m]
        (in place) and wrap a copy of them in a :class:`LaserScan`."""
        cfg = self.config
        mask = self._mask
        np.copyto(ranges, np.inf, where=np.greater(ranges, cfg.range_max, out=mask))
        np.copyto(ranges, -np.inf, where=np.less(ranges, cfg.range_min, out=mask))
        if cfg.noise_std > 0.0 or cfg.dropout_prob > 0.0:
            if rng is None:
                raise ValueError("Lidar.scan needs an rng when noise_std or dropout_prob > 0")
            self._perturb(ranges, rng)
        return LaserScan(
            angle_min=cfg.angle_min,
            angle_increment=cfg.angle_increment,
            range_min=cfg.range_min,
            range_max=cfg.range_max,
            ranges=ranges,
        )

    def _perturb(self, ranges: np.ndarray, rng: np.random.Generator) -> None:
        cfg = self.config
        if cfg.noise_std > 0.0:
            np.isfinite(ranges, out=self._mask)
            rng.standard_normal(out=self._noise)
            self._noise *= cfg.noise_std
            np.add(ranges, self._noise, out=ranges, where=self._mask)
            np.clip(ranges, cfg.range_min, cfg.range_max, out=ranges, where=self._mask)
        if cfg.dropout_prob > 0.0:
            rng.random(out=self._noise)
            np.copyto(ranges, np.nan, where=np.less(self._noise, cfg.dropout_prob, out=self._mask))


class Lidar:
    """Vectorized ray cast of all beams against all walls, polygon edges and circles.

    Per scan, everything is expressed relative to the sensor: obstacle centres are
    gathered onto their edges and circles (obstacles only translate, so their rotated
    body-frame offsets are constant); edges whose back faces the sensor (it cannot see them
    first through a convex polygon, as in pymunk's own query; the walls run clockwise so
    the arena is their front) and geometry beyond ``range_max`` are dropped; the survivors
    are rotated into the sensor frame, where the beam directions are constant, so a single
    matrix product per kind gives the beam/geometry terms for every pair, and each beam's
    range is the minimum over a ``(candidates, beams)`` table.

    A beam-edge hit solves ``t d = A + u E`` (``A`` the edge start relative to the
    sensor, ``E`` the edge) by cross products: ``t = C / D``, ``u = N / D`` with
    ``C = E x A >= 0`` on the front side, ``D = E x d`` and ``N = d x A``; it is a hit iff
    ``0 <= N <= D``. A beam-circle hit is ``t = b - sqrt((r - h)(r + h))`` with
    ``b = d . P``, ``h = d x P``, a hit iff ``t >= 0``.

    Args:
        config: beam layout and sensor model.
        world: the world to observe; its obstacle set is fixed at construction.
    """

    def __init__(self, config: LidarConfig, world: World) -> None:
        if not isinstance(config, LidarConfig):
            raise TypeError(f"Lidar.config must be a LidarConfig, got {type(config).__name__}")
        self.config = config
        self.world = world
        self._output = _ScanOutput(config, world)
        self._build_segments(world)
        self._build_circles(world)
        self._build_beam_matrices()
        n, rows = config.num_beams, self._seg_count + self._circle_count
        self._table = np.empty((max(rows, 1), n))
        self._pairs = np.empty((max(rows, 1), 2 * n))
        self._flags = np.empty((max(rows, 1), n), dtype=bool)
        self._flags2 = np.empty((max(rows, 1), n), dtype=bool)
        self._ranges = np.empty(n)
        self._centres = np.zeros((len(world.obstacles) + 1, 2))  # last row: the walls' origin
        self._relative = np.empty_like(self._centres)

    # ------------------------------------------------------------ geometry tables
    def _build_segments(self, world: World) -> None:
        arena = world.scenario.arena
        walls = np.array(
            [
                (arena.x_min, arena.y_min),
                (arena.x_min, arena.y_max),
                (arena.x_max, arena.y_max),
                (arena.x_max, arena.y_min),
            ]
        )  # clockwise: the arena interior is on every wall's front side
        starts, owners = [walls], [np.full(4, len(world.obstacles))]
        edges = [np.roll(walls, -1, axis=0) - walls]
        for index, offsets in enumerate(world.outline_offsets):
            if offsets is not None:
                starts.append(offsets)
                edges.append(np.roll(offsets, -1, axis=0) - offsets)
                owners.append(np.full(len(offsets), index))
        self._seg_offset = np.concatenate(starts)  # walls: world points, owner at the origin
        self._seg_owner = np.concatenate(owners).astype(np.intp)
        self._seg_count = m = len(self._seg_owner)
        first = np.flatnonzero(np.diff(self._seg_owner, prepend=-1))
        self._poly_starts = first[self._seg_owner[first] < len(world.obstacles)].astype(np.intp)
        self._sensor_inside = False
        edge = np.concatenate(edges)
        self._seg_half_edge = 0.5 * edge
        self._seg_normal = np.column_stack((-edge[:, 1], edge[:, 0]))
        half_length = np.hypot(edge[:, 0], edge[:, 1]) * 0.5
        self._seg_reach_sq = (self.config.range_max + half_length) ** 2
        self._seg_data = np.empty((m, 4))  # (A_x, A_y, E_x, E_y) relative to the sensor
        self._seg_data[:, 2:] = edge
        self._seg_gather = np.empty((m, 2))
        self._seg_mid = np.empty((m, 2))
        self._seg_facing = np.empty(m)
        self._seg_dist_sq = np.empty(m)
        self._seg_keep = np.empty(m, dtype=bool)
        self._seg_keep2 = np.empty(m, dtype=bool)
        self._seg_kept = np.empty((m, 4))
        self._seg_rotated = np.empty((m, 4))
        self._seg_kept_facing = np.empty((m, 1))

    def _build_circles(self, world: World) -> None:
        owners, radii = [], []
        for index, (obstacle, offsets) in enumerate(
            zip(world.obstacles, world.outline_offsets, strict=True)
        ):
            if offsets is None:
                owners.append(index)
                radii.append(float(obstacle.shape.radius))  # type: ignore[union-attr]
        self._circle_owner = np.array(owners, dtype=np.intp)
        self._circle_radius = np.array(radii, dtype=np.float64)
        self._circle_count = k = len(owners)
        self._circle_reach_sq = (self.config.range_max + self._circle_radius) ** 2
        self._circle_radius_sq = self._circle_radius**2
        self._circle_rel = np.empty((k, 2))
        self._circle_dist_sq = np.empty(k)
        self._circle_keep = np.empty(k, dtype=bool)
        self._circle_kept = np.empty((k, 2))
        self._circle_rotated = np.empty((k, 2))
        self._circle_kept_radius = np.empty((k, 1))

    def _build_beam_matrices(self) -> None:
        angles = self.config.angles
        dx, dy = np.cos(angles), np.sin(angles)
        n = len(angles)
        # (A_x, A_y, E_x, E_y) @ W -> [N = d x A | D = E x d] for every beam.
        self._seg_beams = np.zeros((4, 2 * n))
        self._seg_beams[0, :n], self._seg_beams[1, :n] = -dy, dx
        self._seg_beams[2, n:], self._seg_beams[3, n:] = dy, -dx
        # (P_x, P_y) @ W -> [b = d . P | h = d x P].
        self._circle_beams = np.empty((2, 2 * n))
        self._circle_beams[0, :n], self._circle_beams[1, :n] = dx, dy
        self._circle_beams[0, n:], self._circle_beams[1, n:] = -dy, dx

    # ------------------------------------------------------------ scanning
    def scan(self, rng: np.random.Generator | None = None) -> LaserScan:
        """One sweep at the world's current state.

        Args:
            rng: generator for noise and dropout (unused, and may be None, when both are 0).
        """
        x, y, theta = self.world.robot_pose.tolist()
        c, s = math.cos(theta), math.sin(theta)
        # Row vectors times this matrix: world frame -> sensor frame.
        to_sensor = np.array([[c, -s], [s, c]])
        self._centres[:-1] = self.world.obstacle_positions
        np.subtract(self._centres, (x, y), out=self._relative)
        # Divisions by zero (beams parallel to an edge) and square roots of negatives
        # (beams missing a circle) are expected: they yield inf/NaN, never a hit.
        self._sensor_inside = False
        with np.errstate(divide="ignore", invalid="ignore"):
            rows = self._cast_segments(to_sensor)
            rows = self._cast_circles(to_sensor, rows)
        ranges = self._ranges
        if self._sensor_inside:
            # As pymunk's segment query: a beam starting inside a shape hits it at 0.
            ranges.fill(0.0)
        elif rows == 0:
            ranges.fill(np.inf)
        else:
            # fmin skips the NaN of degenerate 0/0 pairs (sensor on an edge's line).
            np.fmin.reduce(self._table[:rows], axis=0, out=ranges)
        return self._output.finish(ranges, rng)

    def _cast_segments(self, to_sensor: np.ndarray) -> int:
        if self._seg_count == 0:
            return 0
        data = self._seg_data
        np.take(self._relative, self._seg_owner, axis=0, out=self._seg_gather)
        np.add(self._seg_offset, self._seg_gather, out=data[:, :2])
        facing = np.vecdot(data[:, :2], self._seg_normal, out=self._seg_facing)  # C
        # The sensor is inside (or on) a convex polygon iff it is behind none of its edges.
        self._sensor_inside = self._poly_starts.size > 0 and bool(
            np.any(np.maximum.reduceat(facing, self._poly_starts) <= 0.0)
        )
        np.add(data[:, :2], self._seg_half_edge, out=self._seg_mid)
        np.vecdot(self._seg_mid, self._seg_mid, out=self._seg_dist_sq)
        keep = np.greater_equal(facing, 0.0, out=self._seg_keep)
        keep &= np.less_equal(self._seg_dist_sq, self._seg_reach_sq, out=self._seg_keep2)
        index = np.flatnonzero(keep)
        m = len(index)
        if m == 0:
            return 0
        kept, rotated = self._seg_kept[:m], self._seg_rotated[:m]
        np.take(data, index, axis=0, out=kept)
        np.matmul(kept.reshape(2 * m, 2), to_sensor, out=rotated.reshape(2 * m, 2))
        pairs = self._pairs[:m]
        np.matmul(rotated, self._seg_beams, out=pairs)
        n = self.config.num_beams
        numer, denom = pairs[:, :n], pairs[:, n:]
        bad, bad2 = self._flags[:m], self._flags2[:m]
        np.less(numer, 0.0, out=bad)
        bad |= np.greater(numer, denom, out=bad2)
        table = self._table[:m]
        kept_facing = self._seg_kept_facing[:m]
        np.take(facing, index, out=kept_facing[:, 0])
        np.divide(kept_facing, denom, out=table)
        np.copyto(table, np.inf, where=bad)
        return m

    def _cast_circles(self, to_sensor: np.ndarray, row: int) -> int:
        if self._circle_count == 0:
            return row
        rel = self._circle_rel
        np.take(self._relative, self._circle_owner, axis=0, out=rel)
        np.vecdot(rel, rel, out=self._circle_dist_sq)
        if np.any(
            np.less_equal(self._circle_dist_sq, self._circle_radius_sq, out=self._circle_keep)
        ):
            self._sensor_inside = True
        keep = np.less_equal(self._circle_dist_sq, self._circle_reach_sq, out=self._circle_keep)
        index = np.flatnonzero(keep)
        k = len(index)
        if k == 0:
            return row
        kept, rotated = self._circle_kept[:k], self._circle_rotated[:k]
        np.take(rel, index, axis=0, out=kept)
        np.matmul(kept, to_sensor, out=rotated)
        pairs = self._pairs[:k]
        np.matmul(rotated, self._circle_beams, out=pairs)
        n = self.config.num_beams
        along, across = pairs[:, :n], pairs[:, n:]
        radius = self._circle_kept_radius[:k]
        np.take(self._circle_radius, index, out=radius[:, 0])
        table = self._table[row : row + k]
        # r^2 - h^2 as (r - h)(r + h): accurate near tangency.
        np.subtract(radius, across, out=table)
        across += radius
        table *= across
        np.sqrt(table, out=table)  # NaN: the beam misses (fmin skips it)
        np.subtract(along, table, out=table)
        # Negative t: the circle is behind the sensor, or the sensor is inside it.
        bad = np.less(table, 0.0, out=self._flags[:k])
        np.copyto(table, np.inf, where=bad)
        return row + k


class PymunkLidar:
    """The same scan as :class:`Lidar` from one pymunk ``segment_query_first`` per beam.

    Slow (a Python loop over beams); use it as a reference and benchmark baseline.

    Args:
        config: beam layout and sensor model.
        world: the world to observe.
    """

    def __init__(self, config: LidarConfig, world: World) -> None:
        if not isinstance(config, LidarConfig):
            raise TypeError(
                f"PymunkLidar.config must be a LidarConfig, got {type(config).__name__}"
            )
        self.config = config
        self.world = world
        self._output = _ScanOutput(config, world)
        self._ranges = np.empty(config.num_beams)

    def scan(self, rng: np.random.Generator | None = None) -> LaserScan:
        """One sweep at the world's current state (see :meth:`Lidar.scan`)."""
        x, y, theta = self.world.robot_pose.tolist()
        dx, dy = self._output.beam_directions(theta)
        reach = self.config.range_max
        query = self.world.space.segment_query_first
        ranges = self._ranges
        ranges.fill(np.inf)
        for i, (ux, uy) in enumerate(zip(dx.tolist(), dy.tolist(), strict=True)):
            hit = query((x, y), (x + reach * ux, y + reach * uy), 0.0, OBSTACLE_FILTER)
            if hit is not None:
                ranges[i] = hit.alpha * reach
        return self._output.finish(ranges, rng)


def make_lidar(config: LidarConfig, world: World) -> Lidar | PymunkLidar:
    """The LiDAR that ``config.backend`` names, observing ``world``."""
    return PymunkLidar(config, world) if config.backend == "pymunk" else Lidar(config, world)
