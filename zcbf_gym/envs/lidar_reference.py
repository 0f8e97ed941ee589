"""The numpy reference ray cast of :class:`~zcbf_gym.envs.lidar.Lidar` (``backend="numpy"``).

:class:`ReferenceCast` makes the candidate rows, the angular culling and the beam
intervals in numpy array operations on preallocated buffers (``out=`` almost
everywhere: fresh temporaries of ~100 KB made the cast ~3x slower through allocator
churn). The compiled kernel :func:`~zcbf_gym.envs.lidar_kernels.cast_rays` does the same
and is tested against it. It is apart from :mod:`~zcbf_gym.envs.lidar` because it is
one algorithm with its own buffers, and the LiDAR front (backend choice, scan skew, the
sensor model) reads the same without it; :func:`beam_terms` is the beam geometry both
backends share.
"""

from __future__ import annotations

import math

import numpy as np

from zcbf_gym.envs.lidar_model import TWO_PI, LidarConfig
from zcbf_gym.envs.world import World

PIECES = 3  # periodic images of a beam interval (see ReferenceCast._build_beams)


def beam_terms(config: LidarConfig) -> tuple[np.ndarray, float]:
    """Per beam, ``(-dy, dx, dy, -dx)`` of its direction ``d`` from beam 0 (the sensor
    frame turned by ``angle_min``), and the period [beams] after which beam indices
    repeat: exactly ``num_beams`` for a full circle, else 2 pi in beams."""
    angles = config.angle_increment * np.arange(config.num_beams)
    dx, dy = np.cos(angles), np.sin(angles)
    terms = np.column_stack((-dy, dx, dy, -dx))
    beams_per_radian = 1.0 / abs(config.angle_increment)
    period = float(config.num_beams) if config.full_circle else TWO_PI * beams_per_radian
    return terms, period


class ReferenceCast:
    """First hits of the beams against the walls, polygon edges and circles, in numpy.

    Each wall, polygon edge and circle is a candidate row ``(W0, W1, W2, W3)`` relative to
    the sensor: an edge from ``A`` to ``B`` is ``(A, B)``, a circle centred at ``P`` is
    ``(P rotated by +90 deg, P)``. With the beam terms ``(-dy, dx, dy, -dx)`` one
    multiply-and-add then gives, for any beam ``d``, ``N = d x A`` and ``M = B x d`` for an
    edge, ``b = d . P`` and ``-h = P x d`` for a circle, and ``atan2`` of the same halves
    gives the bearings that bound the beams each candidate can hit.

    Per scan, edges whose back faces the sensor (it cannot see them first through a convex
    polygon, as in pymunk's own query; the walls run clockwise so the arena is their front)
    and geometry beyond ``range_max`` are dropped. Angular culling: a kept edge covers only
    the beams between its end points' bearings, a circle those within ``asin(r / |P|)`` of
    its centre's bearing; each interval is widened by one beam on either side so rounding
    never loses a hit, and tested on its periodic images (it may wrap through beam 0).
    Only those ``(candidate, beam)`` pairs are evaluated (~400 at 360 beams and 20
    obstacles instead of a dense ~50 x 360 table). The cost is now numpy's per-call
    overhead, not arithmetic: measured in one run against the dense table, 1.1x faster at
    360 beams and 1.2x at 1080. Each beam's range is the minimum over its pairs
    (``np.fmin.at``). An edge whose line passes within 1 nm of the sensor (an end point
    there has no bearing) is tested against every beam.

    A beam-edge hit solves ``t d = A + u E`` (``E = B - A``): ``t = C / D`` with
    ``C = E x A >= 0`` on the front side and ``D = E x d = N + M``; it is a hit iff
    ``N >= 0`` and ``M >= 0``. A beam-circle hit is ``t = b - sqrt((r - h)(r + h))``, a hit
    iff ``t >= 0``.

    Args:
        config: beam layout and sensor model.
        world: the world to observe; its obstacle set is fixed at construction.
    """

    def __init__(self, config: LidarConfig, world: World) -> None:
        self.config = config
        self.world = world
        self._build_beams()
        self._build_candidates(world)
        self._reserve_pairs(4 * config.num_beams + 16 * self._rows)
        self._centres = np.zeros((len(world.obstacles) + 1, 2))  # last row: the walls' origin
        self._relative = np.empty_like(self._centres)
        # Each relative centre p as an edge shift (p, p) and as a circle row (p rotated, p).
        self._shifts = np.empty((len(self._centres), 8))
        self._to_shifts = np.array([[1.0, 0, 1, 0, 0, 1, 1, 0], [0, 1, 0, 1, -1, 0, 0, 1]])
        self._build_views()

    def cast(self, pose: np.ndarray, ranges: np.ndarray) -> None:
        """Write the first-hit range of every beam from the sensor ``pose`` ``(x [m],
        y [m], theta [rad])`` into ``ranges`` [m] (``inf``: no hit within ``range_max``;
        0 on every beam from inside a shape); the sensor model is applied afterwards."""
        if self._select(pose[:2]):
            # As pymunk's segment query: a beam starting inside a shape hits it at 0.
            ranges.fill(0.0)
            return
        ranges.fill(np.inf)
        # Divisions by zero (beams parallel to an edge) and square roots of negatives
        # (beams missing a circle) are expected: they yield inf/NaN, never a hit.
        with np.errstate(divide="ignore", invalid="ignore"):
            self._intervals(float(pose[2]) + self.config.angle_min)
            beam, split = self._expand_pairs()
            if len(beam):
                # fmin: NaN (degenerate 0/0 pairs, sensor on an edge's line) never wins.
                np.fmin.at(ranges, beam, self._cast(beam, split))

    # ------------------------------------------------------------ geometry tables
    def _build_candidates(self, world: World) -> None:
        arena = world.scenario.arena
        walls = np.array(
            [
                (arena.x_min, arena.y_min),
                (arena.x_min, arena.y_max),
                (arena.x_max, arena.y_max),
                (arena.x_max, arena.y_min),
            ]
        )  # clockwise: the arena interior is on every wall's front side
        obstacles = len(world.obstacles)
        starts, owners, circles, radii = [walls], [np.full(4, obstacles)], [], []
        for index, (obstacle, offsets) in enumerate(
            zip(world.obstacles, world.outline_offsets, strict=True)
        ):
            if offsets is None:
                circles.append(index)
                radii.append(float(obstacle.shape.radius))  # type: ignore[union-attr]
            else:
                starts.append(offsets)
                owners.append(np.full(len(offsets), index))
        seg_owner = np.concatenate(owners).astype(np.intp)
        start = np.concatenate(starts)  # walls: world points, owner at the origin
        end = np.concatenate([np.roll(s, -1, axis=0) for s in starts])
        edge = end - start
        self._seg_count = m = len(seg_owner)
        self._circle_count = k = len(circles)
        self._rows = rows = m + k
        first = np.flatnonzero(np.diff(seg_owner, prepend=-1))
        self._poly_starts = first[seg_owner[first] < obstacles].astype(np.intp)
        # |W01 + W23| is sqrt(2) |P| for a circle row.
        self._circle_radius2 = math.sqrt(2.0) * np.asarray(radii, dtype=np.float64)
        # Row index into the (centres, 2 x 4) shift table viewed as (2 centres, 4).
        self._shift_row = np.concatenate((2 * seg_owner, 2 * np.asarray(circles, np.intp) + 1))
        self._offsets = np.zeros((rows, 4))
        self._offsets[:m, :2], self._offsets[:m, 2:] = start, end
        self._seg_normal = np.column_stack((-edge[:, 1], edge[:, 0]))
        edge_length = np.hypot(edge[:, 0], edge[:, 1])
        # |W01 + W23| bound: 2 |edge midpoint| and sqrt(2) |circle centre| within reach.
        reach = self.config.range_max
        self._reach = np.concatenate(
            (2.0 * reach + edge_length, math.sqrt(2.0) * (reach + np.asarray(radii)))
        )
        # C = |E| x (distance to the edge's line): below this, test every beam.
        self._near_facing = np.concatenate((1e-9 * edge_length, np.full(k, -1.0)))
        self._candidates = np.empty((rows, 4))
        self._rotated = np.empty((rows, 4))
        self._numerator = np.empty(rows)  # C for an edge, r for a circle
        self._numerator[m:] = radii
        self._sum = np.empty((rows, 2))
        self._dist = np.empty(rows)
        self._keep = np.empty(rows, dtype=bool)
        self._keep2 = np.empty(rows, dtype=bool)
        self._inside = np.empty(k, dtype=bool)
        self._bearing = np.empty((rows, 2))  # (high, low) bearing in scan order [rad]
        self._half_angle = np.empty((k, 2))
        self._circle_ratio = np.empty(k)
        self._index = np.empty(rows)
        self._index_end = np.empty(rows)
        self._near = np.empty(rows, dtype=bool)
        self._piece_bounds = np.empty((2, rows, PIECES))  # (first, end) x rows x pieces
        self._piece_index = np.empty((2, PIECES * rows), dtype=np.intp)
        self._piece_count = np.empty(PIECES * rows, dtype=np.intp)
        self._piece_end = np.empty(PIECES * rows, dtype=np.intp)
        self._row_count = np.empty(rows, dtype=np.intp)

    def _build_views(self) -> None:
        # Per-row work runs on fixed-size buffers: their slices are built once (a numpy
        # slice costs about as much as a small ufunc call).
        m, rows = self._seg_count, self._rows
        self._obstacle_centres = self._centres[:-1]
        self._shift_table = self._shifts.reshape(-1, 4)
        candidates, rotated = self._candidates, self._rotated
        self._edge_start, self._halves = candidates[:m, :2], (candidates[:, :2], candidates[:, 2:])
        self._facing = self._numerator[:m]  # C
        self._sum_x, self._sum_y = self._sum[:, 0], self._sum[:, 1]
        self._candidate_points = candidates.reshape(2 * rows, 2)
        self._rotated_points = rotated.reshape(2 * rows, 2)
        self._rotated_y, self._rotated_x = rotated[:, 1::2], rotated[:, 0::2]
        self._high, self._low = self._bearing[:, 0], self._bearing[:, 1]
        self._circle_bearing, self._circle_dist = self._bearing[m:], self._dist[m:]
        self._asin, self._acos = self._half_angle[:, 1], self._half_angle[:, 0]
        self._index_column, self._end_column = self._index[:, None], self._index_end[:, None]
        self._keep_column = self._keep[:, None]
        self._piece_lo, self._piece_hi = self._piece_bounds
        self._piece_bounds_flat = self._piece_bounds.reshape(2, -1)
        self._piece_first, self._piece_stop = self._piece_index
        self._piece_count_rows = self._piece_count.reshape(rows, PIECES)
        row_end = self._piece_end.reshape(rows, PIECES)[:, -1]  # pairs up to a row's end
        self._row_end_first, self._row_end_rest, self._row_end_prev = (
            row_end[0:1],
            row_end[1:],
            row_end[:-1],
        )
        self._row_count_first, self._row_count_rest = self._row_count[0:1], self._row_count[1:]
        self._last_edge_piece = PIECES * m - 1

    def _build_beams(self) -> None:
        cfg = self.config
        self._beam_terms, period = beam_terms(cfg)
        self._beams_per_radian = 1.0 / abs(cfg.angle_increment)
        # Interval [u, v] (u from a bearing in [-1.5 pi, 1.5 pi], v - u <= one period)
        # -> pieces [u - 1, v + 2) shifted by +1, 0 and -1 periods: the images that can
        # meet the beams in [0, period). Their floors widen each by >= 1 beam either side.
        shifts = period * np.array([1.0, 0.0, -1.0])
        self._lo_shift = 1.0 - shifts
        self._hi_shift = 2.0 + shifts
        self._beam_count = float(cfg.num_beams)

    def _reserve_pairs(self, capacity: int) -> None:
        self._pair_capacity = capacity
        self._pair_arange = np.arange(capacity, dtype=np.intp)
        self._pair_terms = np.empty((capacity, 4))
        self._pair_sums = np.empty((capacity, 2))
        self._pair_range = np.empty(capacity)
        self._pair_scratch = np.empty(capacity)
        self._pair_flags = np.empty(capacity, dtype=bool)

    # ------------------------------------------------------------ casting
    def _select(self, position: np.ndarray) -> bool:
        """Candidate rows relative to the sensor at ``position``, and which are kept;
        whether the sensor is inside an obstacle."""
        self._obstacle_centres[...] = self.world.obstacle_positions
        np.subtract(self._centres, position, out=self._relative)
        np.matmul(self._relative, self._to_shifts, out=self._shifts)
        rows = self._shift_table.take(self._shift_row, axis=0, out=self._candidates)
        rows += self._offsets
        facing = np.vecdot(self._edge_start, self._seg_normal, out=self._facing)
        # The sensor is inside (or on) a convex polygon iff it is behind none of its edges.
        if self._poly_starts.size and np.maximum.reduceat(facing, self._poly_starts).min() <= 0:
            return True
        np.add(*self._halves, out=self._sum)
        np.hypot(self._sum_x, self._sum_y, out=self._dist)
        if (
            self._circle_count
            and np.less_equal(self._circle_dist, self._circle_radius2, out=self._inside).any()
        ):
            return True
        keep = np.greater_equal(self._numerator, 0.0, out=self._keep)
        keep &= np.less_equal(self._dist, self._reach, out=self._keep2)
        return False

    def _intervals(self, heading: float) -> None:
        """Each row's bearings from beam 0 as beam indices ``[index, index_end]``."""
        c, s = math.cos(heading), math.sin(heading)
        # Row vectors times this matrix: world frame -> frame of beam 0.
        np.matmul(self._candidate_points, np.array([[c, -s], [s, c]]), out=self._rotated_points)
        bearing = np.arctan2(self._rotated_y, self._rotated_x, out=self._bearing)
        if self._circle_count:
            # (P rotated, P) bearings: phi + pi/2, phi -> phi + asin(q), phi - asin(q);
            # q = r / |P| < 1 as the sensor is outside.
            ratio = np.divide(self._circle_radius2, self._circle_dist, out=self._circle_ratio)
            np.arcsin(ratio, out=self._asin)
            np.arccos(ratio, out=self._acos)
            self._circle_bearing -= self._half_angle
        # C >= 0 puts B clockwise of A by at most pi: the edge spans B -> A counterclockwise.
        width = np.subtract(self._high, self._low, out=self._index_end)
        np.mod(width, TWO_PI, out=width)
        np.copyto(
            width, TWO_PI, where=np.less_equal(self._numerator, self._near_facing, out=self._near)
        )
        width *= self._beams_per_radian
        # Bearings lie in [-1.5 pi, pi]: the piece shifts add the 2 pi that makes them >= 0.
        if self.config.clockwise:
            np.multiply(bearing[:, 0], -self._beams_per_radian, out=self._index)
        else:
            np.multiply(self._low, self._beams_per_radian, out=self._index)
        width += self._index

    def _expand_pairs(self) -> tuple[np.ndarray, int]:
        """Beam index of every pair to test (row-major) and the first circle pair's index."""
        lo, hi = self._piece_lo, self._piece_hi
        np.subtract(self._index_column, self._lo_shift, out=lo)
        np.add(self._end_column, self._hi_shift, out=hi)
        np.maximum(lo, 0.0, out=lo)
        np.minimum(hi, self._beam_count, out=hi)
        # Truncation is the floor here: lo >= 0, and a negative hi only ends an empty piece.
        np.copyto(self._piece_index, self._piece_bounds_flat, casting="unsafe")
        counts = np.subtract(self._piece_stop, self._piece_first, out=self._piece_count)
        np.multiply(self._piece_count_rows, self._keep_column, out=self._piece_count_rows)
        np.maximum(counts, 0, out=counts)
        ends = counts.cumsum(out=self._piece_end)
        total = int(ends[-1])
        if total > self._pair_capacity:
            self._reserve_pairs(2 * total)
        self._row_count_first[...] = self._row_end_first
        np.subtract(self._row_end_rest, self._row_end_prev, out=self._row_count_rest)
        # beam = first + (pair index - index of the piece's first pair)
        first = self._piece_first
        first -= ends
        first += counts
        beam = first.repeat(counts)
        beam += self._pair_arange[:total]
        return beam, int(ends[self._last_edge_piece])

    def _cast(self, beam: np.ndarray, split: int) -> np.ndarray:
        """First-hit distance of every pair: edges in ``[0, split)``, then circles."""
        p = len(beam)
        terms = self._beam_terms.take(beam, axis=0, out=self._pair_terms[:p])
        terms *= self._rotated.repeat(self._row_count, axis=0)
        sums = np.add(terms[:, 0::2], terms[:, 1::2], out=self._pair_sums[:p])
        hits = self._numerator.repeat(self._row_count)  # C or r
        flags, scratch = self._pair_flags[:p], self._pair_scratch[:p]
        # Edges: t = C / (N + M), a hit iff N >= 0 and M >= 0.
        numer, other, edge_hits = sums[:split, 0], sums[:split, 1], hits[:split]
        edge_scratch = scratch[:split]
        np.add(numer, other, out=edge_scratch)
        edge_hits /= edge_scratch
        np.minimum(numer, other, out=edge_scratch)
        np.copyto(edge_hits, np.inf, where=np.less(edge_scratch, 0.0, out=flags[:split]))
        # Circles: t = b - sqrt((r - h)(r + h)), a hit iff t >= 0 (NaN: a miss).
        along, across, radius = sums[split:, 0], sums[split:, 1], hits[split:]
        circle_scratch = scratch[split:]
        np.add(radius, across, out=circle_scratch)
        radius -= across
        radius *= circle_scratch
        np.sqrt(radius, out=radius)
        np.subtract(along, radius, out=radius)
        np.copyto(radius, np.inf, where=np.less(radius, 0.0, out=flags[split:]))
        return hits
