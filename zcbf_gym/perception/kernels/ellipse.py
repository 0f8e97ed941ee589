"""Compiled minimum bounding ellipses: every cluster of a scan in one kernel call.

The numpy reference (:func:`zcbf_gym.perception.ellipse.fit_ellipses` with
``backend="numpy"``, solver :func:`zcbf_gym.perception.ellipse_solvers.active_set_newton`)
is batched over clusters, so its cost is the number of numpy calls, not arithmetic. Here
the same algorithm runs one cluster after another in plain loops: the same normalisation,
the same start (extreme points along the principal axes, virtual points for collinear
clusters), one Newton step on the start face, then rounds of the certificate check, the
Khachiyan entering step and one Newton step, stopped by the same certificate
``max_j M_j <= 3 + 2 tolerance``, and the same rescaling to enclose every point.

Every floating-point operation is the reference's, in the reference's order, so the two
backends agree bit for bit (measured: identical rows on the 13861 clusters of the recorded
bag and on 200 synthetic 20-obstacle scans; the tests check 1e-9). That took changes to
the reference, each explained where it is made: its dot products and sums are written
term by term instead of BLAS calls (whose rounding depends on the row's SIMD lane, so
identical padding copies of a point got different values and one was picked as the worst
point), its features are C-ordered (numpy sums along a contiguous axis pairwise), and its
Newton systems are solved by one fixed elimination instead of LAPACK (a regular polygon
has exact ties that the last bit breaks). Where numpy's order is its own (the pairwise sum
of the eight slot weights), the kernel copies it.

Caps that bound the worst case (the reference applies the same ones):
- at most ``max_exact`` clusters get the exact ellipse, those with the most points (ties:
  lower label first), because few points mean a small or far obstacle; the others get
  the covariance fallback;
- at most ``max_rounds`` rounds per cluster; a cluster that runs out keeps its current
  certificate ellipse, rescaled to enclose every point (it is only less tight);
- a solver result that is not finite (never seen; a guard) is replaced by the fallback.

The fallback is the covariance ellipse of the points (with the two virtual points of a
collinear cluster, so that it is not singular), rescaled to enclose every point with the
same margin and widened to ``min_semi_axis``: it encloses every point by construction.
"""

from __future__ import annotations

import math

import numpy as np

from zcbf_gym.common.jit import kernel
from zcbf_gym.perception.ellipse_solvers import (
    COLLINEAR_THICKNESS,
    ENCLOSURE_MARGIN,
    SUPPORT_SLOTS,
)
from zcbf_gym.perception.kernels.ellipse_newton import (
    STATUS_CERTIFIED,
    STATUS_EXACT_CAP,
    STATUS_ITERATION_CAP,
    STATUS_SOLVER_FAILURE,
    solve_cluster,
)

__all__ = [
    "INPUT_EMPTY_CLUSTER",
    "INPUT_LABEL_OUT_OF_RANGE",
    "INPUT_NOT_FINITE",
    "INPUT_OK",
    "STATUS_CERTIFIED",
    "STATUS_EXACT_CAP",
    "STATUS_ITERATION_CAP",
    "STATUS_SOLVER_FAILURE",
    "exact_clusters",
    "fit_ellipses",
]


INPUT_OK = 0
"""Input codes of :func:`fit_ellipses` (the Python layer raises on the others)."""
INPUT_NOT_FINITE = 1
INPUT_LABEL_OUT_OF_RANGE = 2
INPUT_EMPTY_CLUSTER = 3


@kernel
def fit_ellipses(
    points: np.ndarray,
    labels: np.ndarray,
    n_clusters: int,
    tolerance: float,
    min_semi_axis: float,
    max_rounds: int,
    max_exact: int,
    start_newton_steps: int,
) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Ellipse rows ``(k, 5)`` ``[x_c, y_c, a, b, theta]`` and a status per cluster.

    Args: as :func:`zcbf_gym.perception.ellipse.fit_ellipses`, with ``labels`` int64,
    ``max_exact < 0`` for no cap and ``max_rounds`` the rounds cap. The shapes are checked
    there; the values here, in the same pass that sorts the points: the last two outputs
    are an input code (``INPUT_*``) and the offending point or cluster, and the rows are
    meaningless unless the code is :data:`INPUT_OK`.
    """
    k = n_clusters
    rows = np.empty((k, 5))
    status = np.zeros(k, dtype=np.int64)
    counts, starts, order, problem, where = _sorted_by_cluster(points, labels, k)
    if problem != INPUT_OK:
        return rows, status, problem, where
    exact = exact_clusters(counts, max_exact)
    width = counts.max() + 2 if k else 2
    raw_xy, xy, features = np.empty((width, 2)), np.empty((width, 2)), np.empty((width, 6))
    # Scratch arrays, allocated once per call (an allocation costs more than a cluster's
    # arithmetic). Rows of ``slot_columns``: start, candidates, active slots; of
    # ``slot_values``: start weights, weights, Newton solution, Newton direction; of
    # ``moments``: the result, the Newton step's, the inverse.
    slot_columns = np.empty((3, SUPPORT_SLOTS), dtype=np.int64)
    slot_values = np.empty((4, SUPPORT_SLOTS))
    moments = np.empty((3, 6))
    cand_lifted, cand_features = np.empty((SUPPORT_SLOTS, 3)), np.empty((SUPPORT_SLOTS, 6))
    hessian = np.empty((SUPPORT_SLOTS, SUPPORT_SLOTS))
    start, start_weights, result = slot_columns[0], slot_values[0], moments[0]
    threshold = 3.0 + 2.0 * tolerance
    for i in range(k):
        n = counts[i]
        for c in range(n):
            j = order[starts[i] + c]
            raw_xy[c, 0], raw_xy[c, 1] = points[j, 0], points[j, 1]
        frame = _normalise(raw_xy, n, xy)
        collinear = _extreme_points(xy, n, features, frame[3] > 0.0, start, start_weights)
        if exact[i]:
            status[i] = solve_cluster(
                xy, features, n + 2, threshold, max_rounds, start_newton_steps,
                slot_columns, slot_values, cand_lifted, cand_features, moments, hessian,
            )  # fmt: skip
        else:
            _covariance_moments(features, n, collinear, result)
            status[i] = STATUS_EXACT_CAP
        if status[i] == STATUS_SOLVER_FAILURE or not _finish(
            result, raw_xy, n, frame, min_semi_axis, rows[i]
        ):
            _covariance_moments(features, n, collinear, result)
            _finish(result, raw_xy, n, frame, min_semi_axis, rows[i])
            status[i] = STATUS_SOLVER_FAILURE
    return rows, status, INPUT_OK, 0


@kernel
def _sorted_by_cluster(points: np.ndarray, labels: np.ndarray, k: int) -> tuple:
    """Point counts, start offsets and the point indices sorted by cluster (stable, as
    the reference's ``argsort(kind="stable")``), checking the values on the way. Returns
    (counts, starts, order, input code, offending point or cluster)."""
    counts = np.zeros(k, dtype=np.int64)
    starts = np.zeros(k + 1, dtype=np.int64)
    for j in range(labels.shape[0]):
        label = labels[j]
        if not (math.isfinite(points[j, 0]) and math.isfinite(points[j, 1])):
            return counts, starts, starts, INPUT_NOT_FINITE, j
        if label < -1 or label >= k:
            return counts, starts, starts, INPUT_LABEL_OUT_OF_RANGE, j
        if label >= 0:
            counts[label] += 1
    for i in range(k):
        if counts[i] == 0:
            return counts, starts, starts, INPUT_EMPTY_CLUSTER, i
        starts[i + 1] = starts[i] + counts[i]
    order = np.empty(starts[k], dtype=np.int64)
    fill = np.empty(k, dtype=np.int64)
    for i in range(k):
        fill[i] = starts[i]
    for j in range(labels.shape[0]):
        label = labels[j]
        if label >= 0:
            order[fill[label]] = j
            fill[label] += 1
    return counts, starts, order, INPUT_OK, 0


@kernel
def exact_clusters(counts: np.ndarray, max_exact: int) -> np.ndarray:
    """The clusters that get an exact ellipse: all if ``max_exact < 0``, else the
    ``max_exact`` with the most points, ties to the lower label (the reference's stable
    sort). A histogram of the counts, not a sort: compiling ``np.argsort`` costs seconds."""
    k = counts.shape[0]
    exact = np.ones(k, dtype=np.bool_)
    if max_exact < 0 or k <= max_exact:
        return exact
    histogram = np.zeros(counts.max() + 1, dtype=np.int64)
    for i in range(k):
        histogram[counts[i]] += 1
    boundary, above = counts.max(), 0
    while above + histogram[boundary] < max_exact:
        above += histogram[boundary]
        boundary -= 1
    ties_left = max_exact - above
    for i in range(k):
        if counts[i] > boundary:
            continue
        exact[i] = counts[i] == boundary and ties_left > 0
        if exact[i]:
            ties_left -= 1
    return exact


@kernel
def _normalise(raw_xy: np.ndarray, n: int, xy: np.ndarray) -> tuple:
    """Copies of the first point in columns ``n, n+1``; ``xy`` = the points shifted to the
    bounding-box centre and divided by the half-size. Returns (origin x, y, scale,
    is_point as 1.0 or 0.0)."""
    for copy in (n, n + 1):
        raw_xy[copy, 0], raw_xy[copy, 1] = raw_xy[0, 0], raw_xy[0, 1]
    low_x = high_x = raw_xy[0, 0]
    low_y = high_y = raw_xy[0, 1]
    for c in range(1, n):
        low_x = min(low_x, raw_xy[c, 0])
        high_x = max(high_x, raw_xy[c, 0])
        low_y = min(low_y, raw_xy[c, 1])
        high_y = max(high_y, raw_xy[c, 1])
    origin_x, origin_y = 0.5 * (low_x + high_x), 0.5 * (low_y + high_y)
    half_size = 0.5 * max(high_x - low_x, high_y - low_y)
    is_point = half_size <= 1e-9 * max(1.0, max(abs(origin_x), abs(origin_y)))
    scale = 1.0 if is_point else half_size
    inverse_scale = 1.0 / scale
    for c in range(n + 2):
        xy[c, 0] = (raw_xy[c, 0] - origin_x) * inverse_scale
        xy[c, 1] = (raw_xy[c, 1] - origin_y) * inverse_scale
    return origin_x, origin_y, scale, 1.0 if is_point else 0.0


@kernel
def _set_features(xy: np.ndarray, width: int, features: np.ndarray) -> None:
    """``(x^2, 2xy, y^2, 2x, 2y, 1)`` of the first ``width`` columns."""
    for c in range(width):
        x, y = xy[c, 0], xy[c, 1]
        features[c, 0] = x * x
        features[c, 1] = x * y * 2.0
        features[c, 2] = y * y
        features[c, 3] = x * 2.0
        features[c, 4] = y * 2.0
        features[c, 5] = 1.0


@kernel
def _extreme_points(
    xy: np.ndarray,
    n: int,
    features: np.ndarray,
    is_point: bool,
    start: np.ndarray,
    weights: np.ndarray,
) -> bool:
    """Start columns and weights (the extreme points along the principal axes, in place);
    the two virtual points of a collinear cluster (a dummy triangle for a single point) in
    columns ``n, n+1``; fills ``features``. Returns whether the cluster is collinear."""
    _set_features(xy, n + 2, features)
    share = 1.0 / n
    m0 = m1 = m2 = m3 = m4 = 0.0
    for c in range(n):
        m0 += share * features[c, 0]
        m1 += share * features[c, 1]
        m2 += share * features[c, 2]
        m3 += share * features[c, 3]
        m4 += share * features[c, 4]
    cx, cy = 0.5 * m3, 0.5 * m4
    sxx, sxy, syy = m0 - cx * cx, 0.5 * m1 - cx * cy, m2 - cy * cy
    theta = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    cos_t, sin_t = math.cos(theta), math.sin(theta)
    along_max = along_min = xy[0, 0] * cos_t + xy[0, 1] * sin_t
    across_max = across_min = xy[0, 1] * cos_t - xy[0, 0] * sin_t
    start[0] = start[1] = start[2] = start[3] = 0
    for c in range(1, n):
        along = xy[c, 0] * cos_t + xy[c, 1] * sin_t
        across = xy[c, 1] * cos_t - xy[c, 0] * sin_t
        if along > along_max:
            along_max, start[0] = along, c
        if along < along_min:
            along_min, start[1] = along, c
        if across > across_max:
            across_max, start[2] = across, c
        if across < across_min:
            across_min, start[3] = across, c
    for s in range(SUPPORT_SLOTS):
        weights[s] = 0.25 if s < 4 else 0.0
        if s >= 4:
            start[s] = start[0]
    collinear = across_max - across_min < COLLINEAR_THICKNESS or is_point
    if collinear:
        mid_along = 0.5 * (along_max + along_min)
        mid_across = 0.5 * (across_max + across_min)
        for column, sign in ((n, 1.0), (n + 1, -1.0)):
            across = mid_across + sign * 2.0 * COLLINEAR_THICKNESS
            xy[column, 0] = mid_along * cos_t - across * sin_t
            xy[column, 1] = mid_along * sin_t + across * cos_t
        if is_point:
            for c in range(n):
                xy[c, 0], xy[c, 1] = 1.0, 0.0
            xy[n, 0] = xy[n + 1, 0] = -1.0
            xy[n, 1], xy[n + 1, 1] = 0.5, -0.5
        _set_features(xy, n + 2, features)
        start[2], start[3] = n, n + 1
    return collinear


@kernel
def _covariance_moments(features: np.ndarray, n: int, collinear: bool, moments: np.ndarray) -> None:
    """Raw moments (in place) of uniform weights on the points (and the virtual points if
    collinear): the fallback's covariance ellipse."""
    width = n + 2 if collinear else n
    share = 1.0 / width
    for f in range(6):
        moments[f] = 0.0
    for c in range(width):
        for f in range(6):
            moments[f] += share * features[c, f]


@kernel
def _finish(
    moments: np.ndarray,
    raw_xy: np.ndarray,
    n: int,
    frame: tuple,
    min_semi_axis: float,
    row: np.ndarray,
) -> bool:
    """The ellipse row in world coordinates from the raw moments, rescaled to enclose
    every point (the reference's ``ellipse_padding.PaddedClusters.ellipses``); False if
    it is not finite."""
    origin_x, origin_y, scale, is_point = frame
    if is_point > 0.0:
        largest = 0.0
        for c in range(n + 2):
            dx, dy = raw_xy[c, 0] - origin_x, raw_xy[c, 1] - origin_y
            largest = max(largest, dx * dx + dy * dy)
        radius = math.sqrt(largest) * (1.0 + ENCLOSURE_MARGIN)
        row[0], row[1], row[4] = origin_x, origin_y, 0.0
        row[2] = row[3] = max(radius, min_semi_axis)
        return True
    cx, cy = 0.5 * moments[3], 0.5 * moments[4]
    xx, xy_, yy = moments[0] - cx * cx, 0.5 * moments[1] - cx * cy, moments[2] - cy * cy
    mean = 0.5 * (xx + yy)
    larger = mean + math.hypot(0.5 * (xx - yy), xy_)
    smaller = (xx * yy - xy_ * xy_) / larger if larger > 0.0 else 0.0
    theta = 0.5 * math.atan2(2.0 * xy_, xx - yy)
    if theta <= -0.5 * np.pi:
        theta += np.pi
    a = math.sqrt(larger) if larger >= 0.0 else np.nan
    b = max(math.sqrt(max(smaller, 0.0)), 1e-12 * a)
    row[0], row[1] = cx * scale + origin_x, cy * scale + origin_y
    row[2], row[3], row[4] = a * scale, b * scale, theta
    cos_t, sin_t = math.cos(theta), math.sin(theta)
    largest = 0.0
    for c in range(n):
        dx, dy = raw_xy[c, 0] - row[0], raw_xy[c, 1] - row[1]
        along = (dx * cos_t + dy * sin_t) / row[2]
        across = (dy * cos_t - dx * sin_t) / row[3]
        value = along * along + across * across
        if not value <= largest:  # also takes a NaN, which stays
            largest = value if largest == largest else largest
    stretch = math.sqrt(largest) * (1.0 + ENCLOSURE_MARGIN)
    row[2], row[3] = row[2] * stretch, row[3] * stretch
    for entry in range(5):
        if not math.isfinite(row[entry]):
            return False
    row[2], row[3] = max(row[2], min_semi_axis), max(row[3], min_semi_axis)
    return True
