"""Clusters padded to one ``(k, w)`` array for the batched numpy ellipse solvers.

The numpy reference of :mod:`zcbf_gym.perception.ellipse` works on all clusters at once,
so their points are gathered, normalised and padded to a common width here; the start
weights, the warm starts and the final rescaling to enclose every point live here too.
The compiled kernel :mod:`zcbf_gym.perception.kernels.ellipse` does the same per cluster
with the same operations.
"""

from __future__ import annotations

import numpy as np

from zcbf_gym.perception import ellipse_solvers as solvers
from zcbf_gym.perception.ellipse_solvers import COLLINEAR_THICKNESS, ENCLOSURE_MARGIN

# Todd-Yildirim warm start: points whose value under the previous ellipse is within this
# fraction of the largest one start in the support.
WARM_BAND = 0.05
# The same for the Newton method's sector maxima. Wide, because with 1 cm range noise on
# 5-30 cm clusters the old support points' values scatter by tens of percent (measured:
# 0.05-0.3 leave most rows cold; 0.5 gives the fewest rounds; all sectors give more).
NEWTON_WARM_BAND = 0.5


class PaddedClusters:
    """Clusters padded to ``(k, w)`` coordinate arrays, ``w = p_max + 2``, normalised.

    Each cluster is shifted to its bounding-box centre and divided by its half-size (the
    problem is affine invariant, so this only helps conditioning). Padding repeats the
    last real point, which changes neither the maximum of ``V`` nor the argmax (the first
    occurrence wins). The last two columns hold the virtual points of collinear clusters
    (else copies of the first point); a single point gets a dummy triangle there.
    """

    def __init__(self, points: np.ndarray, labels: np.ndarray, n_clusters: int) -> None:
        member = np.flatnonzero(labels >= 0)
        member_labels = labels[member]
        counts = np.bincount(member_labels, minlength=n_clusters)
        if not counts.all():
            missing = int(np.flatnonzero(counts == 0)[0])
            raise ValueError(f"labels: cluster {missing} of n_clusters={n_clusters} has no points")
        order = member[np.argsort(member_labels, kind="stable")]
        p_max = int(counts.max())
        starts = np.cumsum(counts) - counts
        index = starts[:, None] + np.minimum(np.arange(p_max + 2), counts[:, None] - 1)
        index[:, p_max:] = starts[:, None]
        # (k, w, 2) in one gather; x and y below are views of it and of ``lifted``, so
        # that every array is built with a few whole-batch operations (numpy's per-call
        # overhead, not arithmetic, is the cost at this size).
        self.raw = points[order[index]]
        self.raw_x, self.raw_y = self.raw[:, :, 0], self.raw[:, :, 1]
        low, high = self.raw.min(axis=1), self.raw.max(axis=1)
        self.origin = 0.5 * (low + high)
        half_size = 0.5 * (high - low).max(axis=1)
        # All points (numerically) identical: a circle; the solver runs on a dummy triangle.
        self.is_point = half_size <= 1e-9 * np.maximum(1.0, np.abs(self.origin).max(axis=1))
        self.scale = np.where(self.is_point, 1.0, half_size)
        inverse_scale = (1.0 / self.scale)[:, None, None]
        self.lifted = np.ones((*self.raw.shape[:2], 3))
        self.lifted[:, :, :2] = (self.raw - self.origin[:, None]) * inverse_scale
        self.x, self.y = self.lifted[:, :, 0], self.lifted[:, :, 1]
        self.counts = counts
        self.features = solvers.lifted_features(self.lifted)
        self.start, self.start_weights = self._extreme_points(p_max)

    def _extreme_points(self, p_max: int) -> tuple[np.ndarray, np.ndarray]:
        """Start candidates: the extreme points along the principal axes of the real
        points; for collinear clusters the two virtual points replace the minor-axis ones."""
        x, y, k = self.x, self.y, self.x.shape[0]
        real = (np.arange(p_max + 2) < self.counts[:, None]) / self.counts[:, None]
        _, _, sxx, sxy, syy = solvers.scatter(solvers.raw_moments(real, self.features))
        theta = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
        cos_t, sin_t = np.cos(theta)[:, None], np.sin(theta)[:, None]
        along = x * cos_t + y * sin_t
        across = y * cos_t - x * sin_t
        start = np.empty((k, solvers.SUPPORT_SLOTS), dtype=np.int64)
        start[:, 0], start[:, 1] = along.argmax(axis=1), along.argmin(axis=1)
        start[:, 2], start[:, 3] = across.argmax(axis=1), across.argmin(axis=1)
        start[:, 4:] = start[:, :1]
        weights = np.zeros((k, solvers.SUPPORT_SLOTS))
        weights[:, :4] = 0.25
        high, low = across.max(axis=1), across.min(axis=1)
        collinear = (high - low < COLLINEAR_THICKNESS) | self.is_point
        self.collinear = collinear
        if collinear.any():
            self._add_virtual_points(collinear, along, high, low, cos_t[:, 0], sin_t[:, 0])
            start[collinear, 2:4] = [p_max, p_max + 1]
        return start, weights

    def _add_virtual_points(
        self,
        collinear: np.ndarray,
        along: np.ndarray,
        high: np.ndarray,
        low: np.ndarray,
        cos_t: np.ndarray,
        sin_t: np.ndarray,
    ) -> None:
        """Two points at the middle of each collinear segment, 2x the threshold off it (a
        dummy triangle for single points), in the two extra columns."""
        mid_along = 0.5 * (along.max(axis=1) + along.min(axis=1))
        mid_across = 0.5 * (high + low)
        for column, sign in ((-2, 1.0), (-1, -1.0)):
            across = mid_across + sign * 2.0 * COLLINEAR_THICKNESS
            self.x[collinear, column] = (mid_along * cos_t - across * sin_t)[collinear]
            self.y[collinear, column] = (mid_along * sin_t + across * cos_t)[collinear]
        if self.is_point.any():
            self.x[self.is_point] = 1.0
            self.y[self.is_point] = 0.0
            self.x[self.is_point, -2:] = -1.0
            self.y[self.is_point, -2:] = [0.5, -0.5]
        self.features[collinear] = solvers.lifted_features(self.lifted[collinear])

    def covariance_weights(self) -> np.ndarray:
        """Uniform weights on the real points (and the virtual points of collinear
        clusters, so that the covariance is not singular): the capped fallback."""
        width = self.x.shape[1]
        columns = np.arange(width)
        used = (columns < self.counts[:, None]) | (self.collinear[:, None] & (columns >= width - 2))
        return used / used.sum(axis=1, keepdims=True)

    def warm_weights(self, warm_start: np.ndarray | None) -> np.ndarray:
        """Todd-Yildirim start: the extreme points, mixed 50/50 with the points near the
        boundary of the track's previous ellipse (if any)."""
        k, width = self.x.shape
        weights = np.zeros((k, width))
        np.add.at(weights, (np.arange(k)[:, None], self.start[:, :4]), 0.25)
        if warm_start is None:
            return weights
        has_prior = ~np.isnan(warm_start).any(axis=1) & ~self.is_point
        if not np.any(has_prior):
            return weights
        along, across = self._prior_frame(warm_start, has_prior)
        values = along * along + across * across
        relative = values / values.max(axis=1, keepdims=True)
        near = np.maximum(relative - (1.0 - WARM_BAND), 0.0)
        weights[has_prior] = 0.5 * weights[has_prior] + 0.5 * near / near.sum(axis=1)[:, None]
        return weights

    def newton_start(self, warm_start: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """Start slots and weights of :func:`solvers.active_set_newton`.

        A warm row takes, in each of ``SUPPORT_SLOTS`` angular sectors of the track's
        previous ellipse, the point with the largest value under that ellipse, and weights
        equally those within ``NEWTON_WARM_BAND`` of the largest value overall: the points
        near the old boundary, around which the new support lies. Rows with fewer than
        three such points keep the cold start."""
        if warm_start is None:
            return self.start, self.start_weights
        has_prior = ~np.isnan(warm_start).any(axis=1) & ~self.is_point
        if not np.any(has_prior):
            return self.start, self.start_weights
        along, across = self._prior_frame(warm_start, has_prior)
        values = along * along + across * across
        sectors = solvers.SUPPORT_SLOTS
        angle = np.arctan2(across, along)
        sector = np.minimum(
            ((angle + np.pi) * (sectors / (2.0 * np.pi))).astype(np.int64), sectors - 1
        )
        in_sector = sector[:, None, :] == np.arange(sectors)[:, None]
        masked = np.where(in_sector, values[:, None, :], -1.0)
        best = masked.argmax(axis=2)
        best_values = np.take_along_axis(masked, best[:, :, None], axis=2)[:, :, 0]
        near = best_values >= (1.0 - NEWTON_WARM_BAND) * best_values.max(axis=1, keepdims=True)
        count = near.sum(axis=1)
        usable = count >= 3
        rows = np.flatnonzero(has_prior)[usable]
        start, weights = self.start.copy(), self.start_weights.copy()
        start[rows] = best[usable]
        weights[rows] = near[usable] / count[usable, None]
        return start, weights

    def _prior_frame(
        self, warm_start: np.ndarray, has_prior: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Offsets of the points of the rows ``has_prior`` in their previous ellipse's
        frame, divided by its semi-axes (normalised coordinates)."""
        prior = warm_start[has_prior]
        scale = self.scale[has_prior, None]
        dx = self.x[has_prior] - (prior[:, 0:1] - self.origin[has_prior, 0:1]) / scale
        dy = self.y[has_prior] - (prior[:, 1:2] - self.origin[has_prior, 1:2]) / scale
        cos_t, sin_t = np.cos(prior[:, 4:5]), np.sin(prior[:, 4:5])
        semi = np.maximum(prior[:, 2:4] / scale, 1e-6)
        return (dx * cos_t + dy * sin_t) / semi[:, 0:1], (dy * cos_t - dx * sin_t) / semi[:, 1:2]

    def ellipses(self, raw: np.ndarray, min_semi_axis: float) -> np.ndarray:
        """Ellipse rows in world coordinates from the raw moments, rescaled to enclose."""
        cx, cy, sxx, sxy, syy = solvers.scatter(raw)
        larger, smaller, theta = solvers.eigen_2x2(sxx, sxy, syy)
        rows = np.empty((cx.shape[0], 5))
        rows[:, 0], rows[:, 1], rows[:, 4] = cx, cy, theta
        rows[:, 2] = np.sqrt(larger)
        rows[:, 3] = np.maximum(np.sqrt(np.maximum(smaller, 0.0)), 1e-12 * rows[:, 2])
        rows[:, :4] *= self.scale[:, None]
        rows[:, :2] += self.origin
        # The stretch is measured on the rows as returned (centre, angle and semi-axes
        # rounded) and on the points as given, not on S in normalised coordinates: far
        # from the origin the rounding of the centre alone (1e-10 m at 1e6 m) would move a
        # boundary point of a small ellipse out by more than the margin.
        largest = _row_values(rows, self.raw_x, self.raw_y).max(axis=1)
        rows[:, 2:4] *= (np.sqrt(largest) * (1.0 + ENCLOSURE_MARGIN))[:, None]
        point = self.is_point
        if point.any():
            offset_x = self.raw_x[point] - self.origin[point, 0:1]
            offset_y = self.raw_y[point] - self.origin[point, 1:2]
            radius = np.sqrt((offset_x * offset_x + offset_y * offset_y).max(axis=1))
            rows[point, :2] = self.origin[point]
            rows[point, 2:4] = radius[:, None] * (1.0 + ENCLOSURE_MARGIN)
            rows[point, 4] = 0.0
        rows[:, 2:4] = np.maximum(rows[:, 2:4], min_semi_axis)
        return rows


def _row_values(rows: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """:func:`ellipse_values` on coordinate arrays ``x, y`` ``(k, w)``."""
    dx = x - rows[:, 0:1]
    dy = y - rows[:, 1:2]
    cos_t, sin_t = np.cos(rows[:, 4:5]), np.sin(rows[:, 4:5])
    along = (dx * cos_t + dy * sin_t) / rows[:, 2:3]
    across = (dy * cos_t - dx * sin_t) / rows[:, 3:4]
    return along * along + across * across
