"""Minimum bounding ellipses of point clusters (step 2 of the paper's Algorithm 1).

The minimum-area enclosing ellipse of a cluster is the dual of a D-optimal design problem
on the lifted points ``q = (x, y, 1)``: find weights ``u`` on the simplex maximising
``log det X(u)``, ``X(u) = sum_j u_j q_j q_j^T``. With ``M_j = q_j^T X^{-1} q_j`` every
feasible ``u`` certifies ``max_j M_j >= 3`` and the optimum has ``max_j M_j = 3``
(Khachiyan 1996). With ``c = sum u_j p_j`` and ``S = sum u_j (p_j - c)(p_j - c)^T``,
``2 pi sqrt(det S)`` is a lower bound on the minimum area (``det X(u) = det S`` and
``u*`` maximises it), and the ellipse ``(x - c)^T S^{-1} (x - c) <= max_j (M_j - 1)``,
which passes through the farthest point, encloses every point with area
``pi (max_j M_j - 1) sqrt(det S)``. Their ratio ``(max_j M_j - 1) / 2`` certifies how far
from minimal the result is, so the iteration stops at ``max_j M_j <= 3 + 2 tolerance``:
the area is then at most ``1 + tolerance`` times the minimum.

Methods:

- ``"fast"`` (default): the Wolfe-Atwood / Todd-Yildirim iteration (Khachiyan's
  coordinate step plus away steps that take weight off the worst support point) on all
  clusters at once, with the points padded into one ``(k, p_max, 3)`` array, rank-one
  updates of ``X^{-1}`` and of every ``M_j``, per-cluster stopping, an initial support of
  the extreme points along the cluster's principal axes, and optionally a warm start from
  the track's previous ellipse (weights on the points near its boundary).
- ``"khachiyan"``: the textbook iteration (toward steps only, ``X`` rebuilt and inverted
  every step, uniform start), one cluster at a time -- the benchmark baseline.

No convex hull is taken: ``M_j`` is a convex quadratic in the point, so its maximum over a
cluster is always at a hull vertex and interior points never receive weight. Removing
them would only shorten the arrays, and one Qhull call per cluster costs more than the
iterations on the extra columns.

Degenerate clusters: a single point (or identical points) gets a circle of radius
``min_semi_axis``; collinear points (thinner than ``1e-3`` of the cluster size) get two
virtual points just off their line so the design problem stays non-singular -- the result
still encloses every point and is then widened to ``min_semi_axis``. Every returned
ellipse has ``a >= b >= min_semi_axis`` and, after rescaling, encloses every point of its
cluster with a relative margin of ``1e-9`` on both semi-axes, so that
``(p - c)^T M (p - c) <= 1`` still holds after rounding in any representation.
"""

from __future__ import annotations

import numpy as np

ELLIPSE_METHODS = ("fast", "khachiyan")
DEFAULT_TOLERANCE = 5e-3
DEFAULT_MIN_SEMI_AXIS = 0.02
DEFAULT_MAX_ITERATIONS = 1000

ENCLOSURE_MARGIN = 1e-9
# A cluster thinner than this (relative to its half-size) is treated as collinear.
COLLINEAR_THICKNESS = 1e-3
# Warm start: points whose value under the previous ellipse is within this fraction of
# the largest one start in the support.
WARM_BAND = 0.05
_DIMENSION_PLUS_ONE = 3.0


def minimum_bounding_ellipses(
    points: np.ndarray,
    labels: np.ndarray,
    n_clusters: int,
    *,
    tolerance: float = DEFAULT_TOLERANCE,
    min_semi_axis: float = DEFAULT_MIN_SEMI_AXIS,
    warm_start: np.ndarray | None = None,
    method: str = "fast",
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
) -> np.ndarray:
    """Minimum-area enclosing ellipse of every cluster.

    Args:
        points: ``(m, 2)`` points [m].
        labels: ``(m,)`` integer cluster labels, ``-1`` (noise) ignored; every label in
            ``0 .. n_clusters-1`` must occur.
        n_clusters: number of clusters ``k`` (>= 0).
        tolerance: certified relative area excess: the returned area is at most
            ``(1 + tolerance)`` times the minimum, before the ``min_semi_axis`` floor and the
            1e-9 margin (> 0, < 1).
        min_semi_axis: smallest semi-axis [m] of a returned ellipse (> 0).
        warm_start: optional ``(k, 5)`` previous ellipses ``[x_c, y_c, a, b, theta]`` of
            the clusters' tracks; rows with a NaN are ignored (no prior). Only the starting
            weights depend on it, the stopping test does not.
        method: one of :data:`ELLIPSE_METHODS`.
        max_iterations: iteration cap per cluster (> 0); a cluster stopped by it is still
            enclosed, only less tight.

    Returns:
        ``(k, 5)`` rows ``[x_c, y_c, a, b, theta]`` with ``a >= b >= min_semi_axis`` [m]
        and ``theta`` in ``(-pi/2, pi/2]`` [rad], the direction of the ``a`` axis.
    """
    points, labels = _validated(points, labels, n_clusters, tolerance, min_semi_axis, method)
    if not isinstance(max_iterations, (int, np.integer)) or max_iterations < 1:
        raise ValueError(f"max_iterations must be an integer >= 1, got {max_iterations!r}")
    if warm_start is not None:
        warm_start = np.asarray(warm_start, dtype=np.float64)
        if warm_start.shape != (n_clusters, 5):
            raise ValueError(
                f"warm_start must have shape (n_clusters, 5) = ({n_clusters}, 5), "
                f"got {warm_start.shape}"
            )
    if n_clusters == 0:
        return np.empty((0, 5))
    clusters = _PaddedClusters.build(points, labels, n_clusters)
    if method == "khachiyan":
        weights = clusters.textbook_weights(tolerance, max_iterations)
    else:
        initial = clusters.initial_weights(warm_start)
        weights, _ = _todd_yildirim(clusters.lifted, initial, tolerance, max_iterations)
    return clusters.ellipses(weights, float(min_semi_axis))


def minimum_bounding_ellipse(
    points: np.ndarray,
    *,
    tolerance: float = DEFAULT_TOLERANCE,
    min_semi_axis: float = DEFAULT_MIN_SEMI_AXIS,
    warm_start: np.ndarray | None = None,
    method: str = "fast",
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
) -> np.ndarray:
    """Minimum-area enclosing ellipse ``[x_c, y_c, a, b, theta]`` of one cluster.

    Args: as :func:`minimum_bounding_ellipses`, with ``points`` ``(m, 2)``, m >= 1, and
    ``warm_start`` a single ``(5,)`` row.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[0] == 0:
        raise ValueError(f"points must have shape (m, 2) with m >= 1, got {points.shape}")
    warm = None if warm_start is None else np.asarray(warm_start, dtype=np.float64).reshape(1, 5)
    return minimum_bounding_ellipses(
        points,
        np.zeros(points.shape[0], dtype=np.int64),
        1,
        tolerance=tolerance,
        min_semi_axis=min_semi_axis,
        warm_start=warm,
        method=method,
        max_iterations=max_iterations,
    )[0]


def ellipse_shape_matrices(ellipses: np.ndarray) -> np.ndarray:
    """``(k, 2, 2)`` matrices ``M`` with ``(p - c)^T M (p - c) <= 1`` inside each ellipse."""
    ellipses = np.asarray(ellipses, dtype=np.float64).reshape(-1, 5)
    cos_t, sin_t = np.cos(ellipses[:, 4]), np.sin(ellipses[:, 4])
    inv_a2, inv_b2 = ellipses[:, 2] ** -2, ellipses[:, 3] ** -2
    matrices = np.empty((ellipses.shape[0], 2, 2))
    matrices[:, 0, 0] = cos_t**2 * inv_a2 + sin_t**2 * inv_b2
    matrices[:, 1, 1] = sin_t**2 * inv_a2 + cos_t**2 * inv_b2
    matrices[:, 0, 1] = matrices[:, 1, 0] = cos_t * sin_t * (inv_a2 - inv_b2)
    return matrices


def ellipse_values(ellipses: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``((p - c) . u_a / a)^2 + ((p - c) . u_b / b)^2``: <= 1 inside, ``(k, p)``.

    Args:
        ellipses: ``(k, 5)`` rows ``[x_c, y_c, a, b, theta]``.
        points: ``(k, p, 2)`` points, row ``i`` tested against ellipse ``i``.
    """
    ellipses = np.asarray(ellipses, dtype=np.float64).reshape(-1, 5)
    offset = points - ellipses[:, None, :2]
    cos_t, sin_t = np.cos(ellipses[:, 4:5]), np.sin(ellipses[:, 4:5])
    along = offset[..., 0] * cos_t + offset[..., 1] * sin_t
    across = -offset[..., 0] * sin_t + offset[..., 1] * cos_t
    return (along / ellipses[:, 2:3]) ** 2 + (across / ellipses[:, 3:4]) ** 2


class _PaddedClusters:
    """Clusters padded to one ``(k, p_max + 2, 2)`` array in normalised coordinates.

    Each cluster is shifted to its bounding-box centre and divided by its half-size (the
    iteration is affine invariant, so this only helps conditioning). Padding repeats a
    real point, which changes neither the maximum of ``M`` nor the argmax (the first
    occurrence wins); the two extra columns hold the virtual points of collinear clusters.
    """

    def __init__(
        self,
        normalised: np.ndarray,
        lifted: np.ndarray,
        counts: np.ndarray,
        origin: np.ndarray,
        scale: np.ndarray,
        axes: np.ndarray,
        is_point: np.ndarray,
        point_radius: np.ndarray,
    ) -> None:
        self.normalised = normalised
        self.lifted = lifted
        self.counts = counts
        self.origin = origin
        self.scale = scale
        self.axes = axes
        self.is_point = is_point
        self.point_radius = point_radius

    @classmethod
    def build(cls, points: np.ndarray, labels: np.ndarray, n_clusters: int) -> _PaddedClusters:
        member = labels >= 0
        member_labels = labels[member]
        order = np.argsort(member_labels, kind="stable")
        sorted_points = points[member][order]
        counts = np.bincount(member_labels, minlength=n_clusters)
        if np.any(counts == 0):
            missing = int(np.flatnonzero(counts == 0)[0])
            raise ValueError(f"labels: cluster {missing} of n_clusters={n_clusters} has no points")
        p_max = int(counts.max())
        starts = np.cumsum(counts) - counts
        index = starts[:, None] + np.minimum(np.arange(p_max), counts[:, None] - 1)
        raw = sorted_points[index]

        low, high = raw.min(axis=1), raw.max(axis=1)
        origin = 0.5 * (low + high)
        half_size = 0.5 * (high - low).max(axis=1)
        point_radius = np.sqrt(((raw - origin[:, None]) ** 2).sum(axis=2).max(axis=1))
        # All points (numerically) identical: a circle; the iteration runs on a dummy.
        is_point = half_size <= 1e-9 * np.maximum(1.0, np.abs(origin).max(axis=1))
        scale = np.where(is_point, 1.0, half_size)
        normalised = (raw - origin[:, None]) / scale[:, None, None]
        normalised[is_point] = np.array([[1.0, 0.0]])

        real = np.arange(p_max) < counts[:, None]
        axes = _principal_axes(normalised, real)
        normalised = np.concatenate((normalised, normalised[:, [0, 0]]), axis=1)
        normalised[is_point, :3] = np.array([[1.0, 0.0], [-1.0, 0.5], [-1.0, -0.5]])
        across = normalised[:, :p_max] @ axes[:, :, 1:2]
        along = normalised[:, :p_max] @ axes[:, :, 0:1]
        thickness = across.max(axis=(1, 2)) - across.min(axis=(1, 2))
        collinear = (thickness < COLLINEAR_THICKNESS) & ~is_point
        if np.any(collinear):
            # Two virtual points at the middle of the segment, 2x the threshold off it.
            mid_along = 0.5 * (along.max(axis=(1, 2)) + along.min(axis=(1, 2)))
            mid_across = 0.5 * (across.max(axis=(1, 2)) + across.min(axis=(1, 2)))
            for column, sign in ((p_max, 1.0), (p_max + 1, -1.0)):
                offset = mid_across + sign * 2.0 * COLLINEAR_THICKNESS
                virtual = mid_along[:, None] * axes[:, :, 0] + offset[:, None] * axes[:, :, 1]
                normalised[collinear, column] = virtual[collinear]
        lifted = np.concatenate((normalised, np.ones((*normalised.shape[:2], 1))), axis=2)
        return cls(normalised, lifted, counts, origin, scale, axes, is_point, point_radius)

    def initial_weights(self, warm_start: np.ndarray | None) -> np.ndarray:
        """Extreme points along the principal axes; near-boundary points of a warm start."""
        k, p, _ = self.normalised.shape
        rows = np.arange(k)
        weights = np.zeros((k, p))
        projections = self.normalised @ self.axes  # (k, p, 2)
        for extreme in (projections.argmax(axis=1), projections.argmin(axis=1)):
            for axis in (0, 1):
                np.add.at(weights, (rows, extreme[:, axis]), 0.25)
        if warm_start is None:
            return weights
        has_prior = ~np.isnan(warm_start).any(axis=1) & ~self.is_point
        if not np.any(has_prior):
            return weights
        prior = warm_start[has_prior].copy()
        prior[:, :2] = (prior[:, :2] - self.origin[has_prior]) / self.scale[has_prior, None]
        prior[:, 2:4] = np.maximum(prior[:, 2:4] / self.scale[has_prior, None], 1e-6)
        values = ellipse_values(prior, self.normalised[has_prior])
        relative = values / values.max(axis=1, keepdims=True)
        near = np.maximum(relative - (1.0 - WARM_BAND), 0.0)
        warm = near / near.sum(axis=1, keepdims=True)
        # Keep half the extreme-point weights so X stays non-singular if the
        # near-boundary points happen to be collinear.
        weights[has_prior] = 0.5 * weights[has_prior] + 0.5 * warm
        return weights

    def textbook_weights(self, tolerance: float, max_iterations: int) -> np.ndarray:
        """Weights from :func:`_textbook_khachiyan`, one cluster after another."""
        k, width, _ = self.lifted.shape
        weights = np.zeros((k, width))
        for i in range(k):
            columns = np.r_[0 : self.counts[i], width - 2, width - 1]
            if self.is_point[i]:  # the dummy triangle; the result is replaced anyway
                columns = np.arange(width)
            weights[i, columns] = _textbook_khachiyan(
                self.lifted[i, columns], tolerance, max_iterations
            )
        return weights

    def ellipses(self, weights: np.ndarray, min_semi_axis: float) -> np.ndarray:
        """Ellipse rows in world coordinates from the weights, rescaled to enclose."""
        centre = np.einsum("kp,kpi->ki", weights, self.normalised)
        offset = self.normalised - centre[:, None]
        spread = np.einsum("kp,kpi,kpj->kij", weights, offset, offset)
        # Semi-axes^2 of the ellipse of u are the eigenvalues of 2 S.
        a2, b2, theta = _eigen_2x2(2.0 * spread)
        rows = np.column_stack((centre, np.sqrt(a2), np.sqrt(np.maximum(b2, 0.0)), theta))
        rows[:, 3] = np.maximum(rows[:, 3], 1e-12 * rows[:, 2])
        largest = ellipse_values(rows, self.normalised).max(axis=1)
        stretch = np.sqrt(largest) * (1.0 + ENCLOSURE_MARGIN)
        rows[:, 2:4] *= (stretch * self.scale)[:, None]
        rows[:, :2] = rows[:, :2] * self.scale[:, None] + self.origin
        rows[self.is_point, :2] = self.origin[self.is_point]
        rows[self.is_point, 2:4] = self.point_radius[self.is_point, None] * (1.0 + ENCLOSURE_MARGIN)
        rows[self.is_point, 4] = 0.0
        rows[:, 2:4] = np.maximum(rows[:, 2:4], min_semi_axis)
        return rows


def _todd_yildirim(
    lifted: np.ndarray, weights: np.ndarray, tolerance: float, max_iterations: int
) -> tuple[np.ndarray, int]:
    """Batched Khachiyan iteration with away steps (Todd & Yildirim 2007, WA-TY).

    Each iteration moves, per cluster, weight toward the point with the largest ``M``
    (the textbook step) or away from the support point with the smallest ``M``, whichever
    violates optimality more; both with the exact line search of ``log det X``. ``X^{-1}``
    and all ``M_j`` follow from rank-one updates, so an iteration is ~25 small numpy
    calls for all clusters together. Returns the weights and the iterations run.
    """
    k = lifted.shape[0]
    rows = np.arange(k)
    weights = weights.copy()
    inverse, values = _inverse_and_values(lifted, weights)
    threshold = _DIMENSION_PLUS_ONE + 2.0 * tolerance
    iterations = 0
    while iterations < max_iterations:
        toward = values.argmax(axis=1)
        value_toward = values[rows, toward]
        if value_toward.max() <= threshold:
            break
        support_values = np.where(weights > 0.0, values, np.inf)
        away = support_values.argmin(axis=1)
        value_away = support_values[rows, away]
        go_toward = value_toward - 3.0 >= 3.0 - value_away
        index = np.where(go_toward, toward, away)
        value = np.where(go_toward, value_toward, value_away)
        weight = weights[rows, index]
        # Toward: step (M-3)/(3(M-1)) > 0. Away: the same formula is negative, limited
        # to -w/(1-w) where the point leaves the support (a drop step).
        step = (value - 3.0) / (3.0 * np.maximum(value - 1.0, 1e-12))
        drop_limit = -weight / np.maximum(1.0 - weight, 1e-12)
        step = np.where(go_toward, step, np.maximum(step, drop_limit))
        step[value_toward <= threshold] = 0.0

        weights *= (1.0 - step)[:, None]
        weights[rows, index] += step
        dropped = ~go_toward & (step <= drop_limit)
        weights[rows[dropped], index[dropped]] = 0.0

        point = lifted[rows, index]
        direction = np.einsum("kij,kj->ki", inverse, point)
        coefficient = step / (1.0 - step + step * value)
        shrink = 1.0 / (1.0 - step)
        inverse -= coefficient[:, None, None] * direction[:, :, None] * direction[:, None, :]
        inverse *= shrink[:, None, None]
        projection = lifted @ direction[:, :, None]
        values = (values - coefficient[:, None] * projection[:, :, 0] ** 2) * shrink[:, None]
        iterations += 1
        if iterations % 50 == 0:  # refresh against rounding drift of the rank-one updates
            inverse, values = _inverse_and_values(lifted, weights)
    return weights, iterations


def _inverse_and_values(lifted: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    moment = np.einsum("kp,kpi,kpj->kij", weights, lifted, lifted)
    inverse = np.linalg.inv(moment)
    values = np.einsum("kpi,kij,kpj->kp", lifted, inverse, lifted)
    return inverse, values


def _textbook_khachiyan(lifted: np.ndarray, tolerance: float, max_iterations: int) -> np.ndarray:
    """Khachiyan's original iteration on one cluster's lifted points ``(n, 3)``: uniform
    start, toward steps only, ``X`` rebuilt and inverted every iteration."""
    n = lifted.shape[0]
    weights = np.full(n, 1.0 / n)
    threshold = _DIMENSION_PLUS_ONE + 2.0 * tolerance
    for _ in range(max_iterations):
        moment = (lifted * weights[:, None]).T @ lifted
        values = np.einsum("pi,ij,pj->p", lifted, np.linalg.inv(moment), lifted)
        index = int(values.argmax())
        if values[index] <= threshold:
            break
        step = (values[index] - 3.0) / (3.0 * (values[index] - 1.0))
        weights *= 1.0 - step
        weights[index] += step
    return weights


def _principal_axes(normalised: np.ndarray, real: np.ndarray) -> np.ndarray:
    """``(k, 2, 2)`` unit eigenvectors (columns: major, minor) of each cluster's scatter,
    over the real points only (``real`` masks the padding) so padding cannot change them."""
    weights = real / real.sum(axis=1, keepdims=True)
    mean = np.einsum("kp,kpi->ki", weights, normalised)
    centred = normalised - mean[:, None]
    scatter = np.einsum("kp,kpi,kpj->kij", weights, centred, centred)
    _, _, theta = _eigen_2x2(scatter)
    cos_t, sin_t = np.cos(theta), np.sin(theta)
    return np.stack((np.stack((cos_t, sin_t), -1), np.stack((-sin_t, cos_t), -1)), axis=-1)


def _eigen_2x2(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eigenvalues ``larger >= smaller`` and the angle in (-pi/2, pi/2] of the larger's
    eigenvector, of symmetric 2x2 matrices ``(k, 2, 2)``."""
    xx, yy, xy = matrix[:, 0, 0], matrix[:, 1, 1], matrix[:, 0, 1]
    mean = 0.5 * (xx + yy)
    radius = np.hypot(0.5 * (xx - yy), xy)
    larger = mean + radius
    determinant = xx * yy - xy * xy
    # det / larger avoids the cancellation of mean - radius for thin ellipses.
    smaller = np.where(larger > 0.0, determinant / np.where(larger > 0.0, larger, 1.0), 0.0)
    theta = 0.5 * np.arctan2(2.0 * xy, xx - yy)
    theta = np.where(theta <= -0.5 * np.pi, theta + np.pi, theta)
    return larger, smaller, theta


def _validated(
    points: np.ndarray,
    labels: np.ndarray,
    n_clusters: int,
    tolerance: float,
    min_semi_axis: float,
    method: str,
) -> tuple[np.ndarray, np.ndarray]:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"points must have shape (m, 2), got {points.shape}")
    if not np.all(np.isfinite(points)):
        raise ValueError("points must be finite")
    labels = np.asarray(labels)
    if labels.shape != (points.shape[0],) or not np.issubdtype(labels.dtype, np.integer):
        raise ValueError(f"labels must be an integer array of shape ({points.shape[0]},)")
    labels = labels.astype(np.int64, copy=False)
    if not isinstance(n_clusters, (int, np.integer)) or n_clusters < 0:
        raise ValueError(f"n_clusters must be an integer >= 0, got {n_clusters!r}")
    if labels.size and (labels.max() >= n_clusters or labels.min() < -1):
        raise ValueError(f"labels must lie in -1 .. n_clusters-1 = {n_clusters - 1}")
    if not (0.0 < tolerance < 1.0):
        raise ValueError(f"tolerance must be in (0, 1), got {tolerance}")
    if not (np.isfinite(min_semi_axis) and min_semi_axis > 0.0):
        raise ValueError(f"min_semi_axis must be finite and > 0 [m], got {min_semi_axis}")
    if method not in ELLIPSE_METHODS:
        raise ValueError(f"method must be one of {ELLIPSE_METHODS}, got {method!r}")
    return points, labels
