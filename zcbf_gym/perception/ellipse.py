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

Methods (solvers in :mod:`zcbf_gym.perception.ellipse_solvers`, all batched over clusters
except the baseline, all stopped by the certificate above):

- ``"fast"`` (default): an active-set Newton method on at most eight candidate points per
  cluster (the optimum has at most five support points), started from the extreme points
  along the principal axes, or from the points near the track's previous ellipse, with one
  Newton step on that start face before the first check (a cluster of <= 4 hull points is
  then usually certified without a round: 0.63 -> 0.24 ms per scan with one obstacle in
  ``scripts/benchmark_perception.py``, same run).
  Measured 2-9x faster than ``"todd-yildirim"`` per 360-beam scan at tolerance 1e-3
  (``scripts/benchmark_clustering_ellipse.py``, shared machine). The warm start is
  supported but measured 1.4-1.7x slower than a cold start on that benchmark: the old
  support points do not predict the new ones under 1 cm range noise.
- ``"todd-yildirim"``: Khachiyan's coordinate steps plus away steps on all points with
  rank-one updates (the previous default).
- ``"khachiyan"``: the textbook iteration (toward steps only, ``X`` rebuilt and inverted
  every step, uniform start), one cluster at a time -- the benchmark baseline.

Backends (``backend`` argument, ``PerceptionConfig.backend``): ``"numba"`` (default) runs
``"fast"`` for all clusters in one call of the compiled kernel
:mod:`zcbf_gym.perception.kernels.ellipse`; ``"numpy"`` runs the batched reference. They
agree bit for bit (the reference sums in a fixed order for that, see the kernel module).
The reference methods and a warm start always run the numpy code.

Caps bound the worst case of a scan; each capped row still encloses every point and is
reported in the status that :func:`fit_ellipses` returns (:func:`fallback_counts` makes
the pipeline's diagnostics of it):

- ``max_exact``: only the clusters with the most points get the exact ellipse, the others
  the covariance ellipse of their points rescaled to enclose them (a few more loops over
  their points instead of rounds of Newton steps);
- ``max_iterations``: a cluster that runs out keeps its last certificate ellipse rescaled
  to enclose every point;
- a non-finite solver result (a guard; never seen) is replaced by the covariance ellipse.

Measured with ``python scripts/benchmark_ellipse_kernel.py`` (shared 2-core machine,
``np.add`` on 8 floats at 0.55-0.97 us): 20 obstacles, 360 beams, 18 clusters per scan:
kernel 25 us per scan, numpy reference 1.8 ms; 4000 random beams, 208 clusters: kernel
0.27 ms with ``max_exact=64`` (0.35 ms without), reference 0.19 s. With the caps a scan
costs at most about ``max_iterations + 5`` passes over the points of the ``max_exact``
largest clusters plus a few passes over the others. First call: 11 s compiling with an
empty cache, 0.3 s loading from it.

No convex hull is taken: ``M_j`` is a convex quadratic in the point, so its maximum over a
cluster is always at a hull vertex and interior points never receive weight; one check
of all points costs one small matmul, less than a Qhull call per cluster.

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

from zcbf_gym.common.validation import check_choice, check_int, check_real
from zcbf_gym.perception import ellipse_solvers as solvers
from zcbf_gym.perception.ellipse_padding import NEWTON_WARM_BAND, WARM_BAND, PaddedClusters
from zcbf_gym.perception.ellipse_solvers import COLLINEAR_THICKNESS, ENCLOSURE_MARGIN
from zcbf_gym.perception.kernels import ellipse as ellipse_kernels

__all__ = [
    "BACKENDS",
    "COLLINEAR_THICKNESS",
    "ELLIPSE_METHODS",
    "ENCLOSURE_MARGIN",
    "NEWTON_WARM_BAND",
    "STATUS_CERTIFIED",
    "STATUS_EXACT_CAP",
    "STATUS_ITERATION_CAP",
    "STATUS_SOLVER_FAILURE",
    "WARM_BAND",
    "ellipse_shape_matrices",
    "ellipse_values",
    "fallback_counts",
    "fit_ellipses",
    "minimum_bounding_ellipse",
    "minimum_bounding_ellipses",
]

ELLIPSE_METHODS = ("fast", "todd-yildirim", "khachiyan")
DEFAULT_TOLERANCE = 5e-3
DEFAULT_MIN_SEMI_AXIS = 0.02
DEFAULT_MAX_ITERATIONS = 1000
STATUS_CERTIFIED = ellipse_kernels.STATUS_CERTIFIED
STATUS_ITERATION_CAP = ellipse_kernels.STATUS_ITERATION_CAP
STATUS_EXACT_CAP = ellipse_kernels.STATUS_EXACT_CAP
STATUS_SOLVER_FAILURE = ellipse_kernels.STATUS_SOLVER_FAILURE
BACKENDS = ("numba", "numpy")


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
    max_exact: int | None = None,
    backend: str = "numba",
) -> np.ndarray:
    """Minimum-area enclosing ellipse of every cluster: the rows of :func:`fit_ellipses`."""
    return fit_ellipses(
        points,
        labels,
        n_clusters,
        tolerance=tolerance,
        min_semi_axis=min_semi_axis,
        warm_start=warm_start,
        method=method,
        max_iterations=max_iterations,
        max_exact=max_exact,
        backend=backend,
    )[0]


def fit_ellipses(
    points: np.ndarray,
    labels: np.ndarray,
    n_clusters: int,
    *,
    tolerance: float = DEFAULT_TOLERANCE,
    min_semi_axis: float = DEFAULT_MIN_SEMI_AXIS,
    warm_start: np.ndarray | None = None,
    method: str = "fast",
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
    max_exact: int | None = None,
    backend: str = "numba",
) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-area enclosing ellipse of every cluster, and how each one was found.

    Every returned ellipse encloses every point of its cluster, whatever cap applied.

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
        max_iterations: iteration cap per cluster (> 0; rounds of ``"fast"``); a cluster
            stopped by it keeps its last certificate ellipse, rescaled to enclose every
            point, only less tight (status :data:`STATUS_ITERATION_CAP`).
        max_exact: at most this many clusters (>= 0; ``None``: all) get the exact ellipse,
            those with the most points (ties: lower label first), since few points mean a
            small or far obstacle. The others get the covariance ellipse of their points
            rescaled to enclose them (status :data:`STATUS_EXACT_CAP`), which bounds the
            worst case of a scan with very many clusters.
        backend: ``"numba"`` (one compiled kernel call for all clusters,
            :mod:`zcbf_gym.perception.kernels.ellipse`) or ``"numpy"`` (the batched
            reference). Both agree to 1e-9; the reference methods ``"todd-yildirim"`` and
            ``"khachiyan"`` and a warm start always run the numpy code.

    Returns:
        ``(k, 5)`` rows ``[x_c, y_c, a, b, theta]`` with ``a >= b >= min_semi_axis`` [m]
        and ``theta`` in ``(-pi/2, pi/2]`` [rad], the direction of the ``a`` axis; and the
        ``(k,)`` status of each row (:data:`STATUS_CERTIFIED`, :data:`STATUS_ITERATION_CAP`,
        :data:`STATUS_EXACT_CAP` or :data:`STATUS_SOLVER_FAILURE`, a guard that has not
        been seen to trigger: the covariance ellipse replaced a non-finite result).
    """
    _validate_caps(max_iterations, max_exact, backend)
    compiled = backend == "numba" and method == "fast" and warm_start is None
    points, labels = _validated(
        points, labels, n_clusters, tolerance, min_semi_axis, method, values=not compiled
    )
    if warm_start is not None:
        warm_start = np.asarray(warm_start, dtype=np.float64)
        if warm_start.shape != (n_clusters, 5):
            raise ValueError(
                f"warm_start must have shape (n_clusters, 5) = ({n_clusters}, 5), "
                f"got {warm_start.shape}"
            )
    if compiled:
        return _fit_compiled(
            points, labels, n_clusters, tolerance, min_semi_axis, max_iterations, max_exact
        )
    if n_clusters == 0:
        return np.empty((0, 5)), np.empty(0, dtype=np.int64)
    clusters = PaddedClusters(points, labels, n_clusters)
    exact = solvers.exact_clusters(clusters.counts, max_exact)
    status = np.where(exact, STATUS_CERTIFIED, STATUS_EXACT_CAP)
    raw = solvers.raw_moments(clusters.covariance_weights(), clusters.features)
    if exact.any():
        rows = np.flatnonzero(exact)
        raw[rows], certified = _exact_moments(
            clusters, rows, warm_start, method, tolerance, max_iterations
        )
        status[rows[~certified]] = STATUS_ITERATION_CAP
    ellipses = clusters.ellipses(raw, float(min_semi_axis))
    failed = ~np.isfinite(ellipses).all(axis=1)
    if failed.any():
        fallback = solvers.raw_moments(clusters.covariance_weights(), clusters.features)
        ellipses[failed] = clusters.ellipses(fallback, float(min_semi_axis))[failed]
        status[failed] = STATUS_SOLVER_FAILURE
    return ellipses, status


def fallback_counts(status: np.ndarray) -> dict[str, int]:
    """Diagnostics of :func:`fit_ellipses`' status: ``n_ellipse_fallback`` rows not
    certified, of them ``n_ellipse_capped`` beyond ``max_exact``,
    ``n_ellipse_unconverged`` out of iterations, ``n_ellipse_failed`` solver failures."""
    counts = np.bincount(status, minlength=4)
    return {
        "n_ellipse_fallback": int(status.size - counts[STATUS_CERTIFIED]),
        "n_ellipse_capped": int(counts[STATUS_EXACT_CAP]),
        "n_ellipse_unconverged": int(counts[STATUS_ITERATION_CAP]),
        "n_ellipse_failed": int(counts[STATUS_SOLVER_FAILURE]),
    }


def _exact_moments(
    clusters: PaddedClusters,
    rows: np.ndarray,
    warm_start: np.ndarray | None,
    method: str,
    tolerance: float,
    max_iterations: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Raw moments of the solver's weights for the clusters ``rows``, and whether each
    one is certified (``max_j M_j <= 3 + 2 tolerance``)."""
    features, lifted = clusters.features[rows], clusters.lifted[rows]
    if method == "fast":
        start, start_weights = clusters.newton_start(warm_start)
        raw, largest, _ = solvers.active_set_newton(
            features, lifted, start[rows], start_weights[rows], tolerance, max_iterations
        )
    else:
        if method == "khachiyan":
            weights = solvers.textbook_weights(
                lifted, clusters.counts[rows], tolerance, max_iterations
            )
        else:
            initial = clusters.warm_weights(warm_start)[rows]
            weights, _ = solvers.todd_yildirim(lifted, initial, tolerance, max_iterations)
        raw = solvers.raw_moments(weights, features)
        largest = solvers.values(features, solvers.inverse_moment(raw)).max(axis=1)
    return raw, largest <= 3.0 + 2.0 * tolerance


def minimum_bounding_ellipse(
    points: np.ndarray,
    *,
    tolerance: float = DEFAULT_TOLERANCE,
    min_semi_axis: float = DEFAULT_MIN_SEMI_AXIS,
    warm_start: np.ndarray | None = None,
    method: str = "fast",
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
    backend: str = "numba",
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
        backend=backend,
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


def _validate_caps(max_iterations: int, max_exact: int | None, backend: str) -> None:
    check_int("", "max_iterations", max_iterations, low=1)
    if max_exact is not None:
        check_int("", "max_exact", max_exact, low=0)
    check_choice("", "backend", backend, BACKENDS)


def _fit_compiled(
    points: np.ndarray,
    labels: np.ndarray,
    n_clusters: int,
    tolerance: float,
    min_semi_axis: float,
    max_iterations: int,
    max_exact: int | None,
) -> tuple[np.ndarray, np.ndarray]:
    """The kernel call; it checks the values (finite points, labels in range, no empty
    cluster) in its first pass over the points, which costs less than numpy's checks."""
    # Contiguous arrays only: another memory layout would compile another specialisation
    # (seconds) in the middle of an episode.
    rows, status, problem, where = ellipse_kernels.fit_ellipses(
        np.ascontiguousarray(points),
        np.ascontiguousarray(labels),
        int(n_clusters),
        float(tolerance),
        float(min_semi_axis),
        int(max_iterations),
        -1 if max_exact is None else int(max_exact),
        solvers.START_NEWTON_STEPS,
    )
    if problem == ellipse_kernels.INPUT_NOT_FINITE:
        raise ValueError(f"points must be finite (point {where} is not)")
    if problem == ellipse_kernels.INPUT_LABEL_OUT_OF_RANGE:
        raise ValueError(f"labels must lie in -1 .. n_clusters-1 = {n_clusters - 1}")
    if problem == ellipse_kernels.INPUT_EMPTY_CLUSTER:
        raise ValueError(f"labels: cluster {where} of n_clusters={n_clusters} has no points")
    return rows, status


def _validated(
    points: np.ndarray,
    labels: np.ndarray,
    n_clusters: int,
    tolerance: float,
    min_semi_axis: float,
    method: str,
    values: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Shapes and parameters always; the values of points and labels only if ``values``
    (the kernel checks them itself)."""
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"points must have shape (m, 2), got {points.shape}")
    if values and not np.all(np.isfinite(points)):
        raise ValueError("points must be finite")
    labels = np.asarray(labels)
    if labels.shape != (points.shape[0],) or labels.dtype.kind not in "iu":
        raise ValueError(f"labels must be an integer array of shape ({points.shape[0]},)")
    labels = labels.astype(np.int64, copy=False)
    check_int("", "n_clusters", n_clusters, low=0)
    if values and labels.size and (labels.max() >= n_clusters or labels.min() < -1):
        raise ValueError(f"labels must lie in -1 .. n_clusters-1 = {n_clusters - 1}")
    check_real(
        "", "tolerance", tolerance, low=0.0, high=1.0, low_inclusive=False, high_inclusive=False
    )
    check_real("", "min_semi_axis", min_semi_axis, low=0.0, low_inclusive=False)
    check_choice("", "method", method, ELLIPSE_METHODS)
    return points, labels
