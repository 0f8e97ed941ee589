"""Batched solvers of the minimum-area enclosing ellipse's dual (a D-optimal design).

For points ``p_j`` and weights ``u`` on the simplex, ``c = sum u_j p_j`` and
``S = sum u_j (p_j - c)(p_j - c)^T``; ``V_j = (p_j - c)^T S^{-1} (p_j - c)`` equals
``M_j - 1`` with ``M_j = q_j^T X(u)^{-1} q_j`` on the lifted points ``q = (x, y, 1)``. Every
``u`` gives the enclosing ellipse ``(x - c)^T S^{-1} (x - c) <= max_j V_j`` and the lower
bound ``2 pi sqrt(det S)`` on the minimum area, so ``max_j V_j <= 2 + 2 tolerance``
certifies an area within ``1 + tolerance`` of the minimum (see :mod:`.ellipse`).

All solvers work on clusters padded to ``(k, w)`` coordinate arrays (normalised, so that
every cluster spans about ``[-1, 1]``) and return the moments ``(cx, cy, sxx, sxy, syy)``
plus ``max_j V_j`` per cluster, so the caller can build the enclosing ellipse.

- :func:`active_set_newton` (the ``"fast"`` method): the optimum is fixed by at most five
  support points, so the weights live on ``SUPPORT_SLOTS`` candidate slots per cluster.
  Each round checks all points once (the certificate), moves weight to the worst point by
  Khachiyan's exact line search (it enters a slot), then takes Newton steps on the face of
  the slots with positive weight: maximise ``log det X(u)`` with ``sum u = 1``; the
  Hessian is ``-(K o K)`` with ``K_ij = 1 + d_i^T S^{-1} d_j`` and, because
  ``(K o K) u = M``, the Newton point is ``2u - y / sum(y)`` with ``(K o K) y = 1``. A ratio
  test keeps the weights non-negative and drops the point that reaches zero. Newton
  converges quadratically, so a round or two after a good start usually certifies.
  Everything is elementwise on ``(k, w)``, ``(k, C)`` and ``(k, C, C)`` arrays plus one
  batched elimination per Newton step: the cost is the number of numpy calls, not the
  number of points. Sums run in a fixed order (no BLAS or LAPACK) so that the compiled
  kernel :mod:`zcbf_gym.perception.kernels.ellipse` gives the same bits; that made this
  reference 1.4-1.5x slower than with ``np.matmul``/``np.linalg.solve`` (ellipse stage
  on the 20-obstacle scene of ``scripts/benchmark_ellipse_kernel.py``, the code of commit
  58c12fb loaded beside this one in one process, interleaved; 0.93 vs 1.31 ms per scan).
- :func:`todd_yildirim`: Khachiyan's coordinate steps plus away steps (Todd & Yildirim
  2007) on all points, with rank-one updates (the previous default, kept for comparison).
- :func:`textbook_khachiyan`: the original iteration, one cluster at a time, uniform start,
  ``X`` rebuilt and inverted every step -- the benchmark baseline.
"""

from __future__ import annotations

import numpy as np

Moments = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]

# Candidate slots per cluster: the <= 5 support points plus room for entering points
# (and duplicates of the start, which are harmless: they split one weight).
SUPPORT_SLOTS = 8
# Newton steps after each entering step. One: two or three solve the new face better and
# save rounds, but a Newton step costs about three checks (measured on 360-beam scans:
# one step needs the fewest numpy calls in total).
NEWTON_STEPS_PER_ROUND = 1
# Newton steps on the starting face before the first check. Measured on the scans of
# scripts/benchmark_perception.py and the recorded bag: one step certifies most clusters of
# <= 4 hull points at once and saves about one round per scan; more steps save no rounds.
START_NEWTON_STEPS = 1
# Tikhonov term of the Newton system. (K o K) is singular when the face holds points that
# do not change X independently (duplicates, >= 4 collinear, 6 on a conic); those null
# directions are orthogonal to the right-hand side 1, so the ridge only picks the
# minimum-norm step.
NEWTON_RIDGE = 1e-10
# Weights below this after a ratio-test step are rounding residue of a dropped point.
DROP_WEIGHT = 1e-12
# Relative margin on both semi-axes of every returned ellipse, so that enclosure survives
# rounding in any representation (see :mod:`.ellipse`).
ENCLOSURE_MARGIN = 1e-9
# A cluster thinner than this (relative to its half-size) is treated as collinear.
COLLINEAR_THICKNESS = 1e-3


def exact_clusters(counts: np.ndarray, max_exact: int | None) -> np.ndarray:
    """Mask of the clusters that get the exact ellipse: all if ``max_exact`` is ``None``,
    else the ``max_exact`` with the most points, ties to the lower label (a stable sort)."""
    exact = np.ones(counts.shape[0], dtype=bool)
    if max_exact is not None and counts.shape[0] > max_exact:
        exact[:] = False
        exact[np.argsort(-counts, kind="stable")[:max_exact]] = True
    return exact


def quadratic_features(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``(k, w, 6)`` features ``(x^2, 2xy, y^2, 2x, 2y, 1)``: with them, ``u @ features`` is
    the upper triangle of ``X(u)`` (off-diagonals doubled) and ``features @ coefficients``
    is ``q^T X^{-1} q`` for ``coefficients`` the upper triangle of ``X^{-1}``."""
    return np.stack((x * x, 2.0 * x * y, y * y, 2.0 * x, 2.0 * y, np.ones_like(x)), axis=2)


def lifted_features(lifted: np.ndarray) -> np.ndarray:
    """:func:`quadratic_features` from lifted points ``(k, w, 3)`` ``(x, y, 1)``: two
    gathers and two products instead of six arrays stacked (same values)."""
    # C order: the gathers' layout (feature axis outermost) would make the sum over points
    # in :func:`raw_moments` numpy's pairwise sum instead of the sequential one.
    return np.multiply(
        lifted[:, :, _FEATURE_FIRST] * lifted[:, :, _FEATURE_SECOND], _FEATURE_FACTOR, order="C"
    )


def scatter(raw: np.ndarray) -> Moments:
    """Centre and scatter ``(cx, cy, sxx, sxy, syy)`` from raw moments ``u @ features``."""
    cx, cy = 0.5 * raw[:, 3], 0.5 * raw[:, 4]
    return cx, cy, raw[:, 0] - cx * cx, 0.5 * raw[:, 1] - cx * cy, raw[:, 2] - cy * cy


def inverse_moment(raw: np.ndarray) -> np.ndarray:
    """Upper triangle of ``X(u)^{-1}`` in feature order ``(00, 01, 11, 02, 12, 22)``,
    ``(k, 6)``, from raw moments ``(k, 6)``: the adjugate of the symmetric 3x3 in closed
    form (a third of the time of ``np.linalg.inv`` on ``(k, 3, 3)``, which would also raise
    on a singular ``X``). The ridge keeps ``X`` invertible if the weights ever sit on
    collinear points (then ``M`` is huge but finite)."""
    entries = (raw * _FEATURE_TO_MOMENT + _MOMENT_RIDGE).T
    cofactors = (
        entries[_COFACTOR_A] * entries[_COFACTOR_B] - entries[_COFACTOR_C] * entries[_COFACTOR_D]
    )
    det = entries[0] * cofactors[0] + entries[1] * cofactors[1] + entries[3] * cofactors[3]
    return (cofactors / np.maximum(det, 1e-300)).T


def values(features: np.ndarray, inverse: np.ndarray) -> np.ndarray:
    """``M_j = q_j^T X^{-1} q_j``, ``(k, w)``, from :func:`inverse_moment`.

    Summed term by term in feature order rather than by ``np.matmul``: BLAS may round
    rows differently (SIMD lanes, FMA, remainder loops), so identical points (the padding
    copies) got different values and the argmax picked a copy instead of the point itself,
    changing the trajectory; the compiled kernel sums in this same order, bit for bit."""
    total = features[:, :, 0] * inverse[:, None, 0]
    for f in range(1, 6):
        total += features[:, :, f] * inverse[:, None, f]
    return total


def active_set_newton(
    features: np.ndarray,
    lifted: np.ndarray,
    start: np.ndarray,
    start_weights: np.ndarray,
    tolerance: float,
    max_rounds: int,
    start_newton_steps: int = START_NEWTON_STEPS,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Active-set Newton method on ``SUPPORT_SLOTS`` candidate points per cluster.

    Args:
        features: ``(k, w, 6)`` :func:`quadratic_features` of the padded clusters.
        lifted: ``(k, w, 3)`` lifted points ``(x, y, 1)``.
        start: ``(k, C)`` column indices of the starting candidates (``C`` =
            :data:`SUPPORT_SLOTS`).
        start_weights: ``(k, C)`` their weights (>= 0, rows sum to one, the points with
            positive weight not all collinear).
        tolerance: certified relative area excess (> 0).
        max_rounds: cap on the enter/Newton/check rounds per cluster (>= 1).
        start_newton_steps: Newton steps on the starting face, every row, before the first
            check (>= 0). The start holds the support of clusters of <= 4 hull points and
            most of it otherwise, so one step saves about one round per scan.

    Returns:
        The raw moments ``u @ features`` of the final weights ``(k, 6)``, ``max_j M_j``
        under them ``(k,)``, and the rounds run. A cluster stops changing once certified,
        so a batch gives the same rows as each cluster alone.
    """
    k = features.shape[0]
    every = np.arange(k)[:, None]
    candidates = start.copy()
    weights = start_weights
    cand_features = features[every, candidates]
    cand_lifted = lifted[every, candidates]
    threshold = 3.0 + 2.0 * tolerance
    done = np.zeros(k, dtype=bool)
    for _ in range(start_newton_steps):
        weights = _newton_step(cand_lifted, weights, done, _inverse(weights, cand_features))
    rounds = 0
    while True:
        raw = raw_moments(weights, cand_features)
        all_values = values(features, inverse_moment(raw))
        worst = all_values.argmax(axis=1)
        largest = all_values[every[:, 0], worst]
        done |= largest <= threshold
        if done.all() or rounds == max_rounds:
            return raw, largest, rounds
        rounds += 1
        rows = np.flatnonzero(~done)
        worst = worst[rows]
        slot = _enter(candidates, weights, rows, worst, largest[rows])
        cand_features[rows, slot] = features[rows, worst]
        cand_lifted[rows, slot] = lifted[rows, worst]
        for _ in range(NEWTON_STEPS_PER_ROUND):
            weights = _newton_step(cand_lifted, weights, done, _inverse(weights, cand_features))


def _inverse(weights: np.ndarray, cand_features: np.ndarray) -> np.ndarray:
    return inverse_moment(raw_moments(weights, cand_features))


def raw_moments(weights: np.ndarray, features: np.ndarray) -> np.ndarray:
    """``u @ features`` per cluster: ``(k, 6)`` from weights ``(k, n)`` and ``(k, n, 6)``.

    A sum over axis 1 of a C-ordered product (numpy then adds the points one after the
    other, checked bit for bit; along a contiguous axis it would sum pairwise) instead of
    ``np.matmul`` (BLAS order), so that the compiled kernel adds them in the same order."""
    return np.multiply(weights[:, :, None], features, order="C").sum(axis=1)


def _enter(
    candidates: np.ndarray,
    weights: np.ndarray,
    rows: np.ndarray,
    worst: np.ndarray,
    largest: np.ndarray,
) -> np.ndarray:
    """Khachiyan's step toward the worst point of each row in ``rows`` (in place): it
    takes a slot (its own if it is a candidate already, else an empty one, else the
    lightest one, whose weight is dropped first). Returns the slots."""
    own = candidates[rows] == worst[:, None]
    has_own = own.any(axis=1)
    row_weights = weights[rows]
    slot = np.where(has_own, own.argmax(axis=1), row_weights.argmin(axis=1))
    index = (np.arange(rows.size), slot)
    kept = np.where(has_own, row_weights[index], 0.0)
    # Exact line search of log det along e_j - u: step (M - 3) / (3 (M - 1)).
    step = (largest - 3.0) / (3.0 * (largest - 1.0))
    row_weights[index] = 0.0
    others = np.maximum(row_weights.sum(axis=1), 1e-300)
    row_weights *= ((1.0 - step) * (1.0 - kept) / others)[:, None]
    row_weights[index] = (1.0 - step) * kept + step
    weights[rows] = row_weights
    candidates[rows, slot] = worst
    return slot


def _newton_step(
    cand_lifted: np.ndarray, weights: np.ndarray, frozen: np.ndarray, inverse: np.ndarray
) -> np.ndarray:
    """One Newton step of ``log det X(u)`` on the face ``u > 0`` (rows in ``frozen`` are
    left alone), cut by the ratio test at the first weight that reaches zero."""
    symmetric = inverse[:, _UPPER_TO_SYMMETRIC].reshape(-1, 3, 3)
    # Both products summed term by term (not by matmul), in the kernel's order.
    half = cand_lifted[:, :, 0, None] * symmetric[:, None, 0]
    half += cand_lifted[:, :, 1, None] * symmetric[:, None, 1]
    half += cand_lifted[:, :, 2, None] * symmetric[:, None, 2]
    gram = half[:, :, None, 0] * cand_lifted[:, None, :, 0]
    gram += half[:, :, None, 1] * cand_lifted[:, None, :, 1]
    gram += half[:, :, None, 2] * cand_lifted[:, None, :, 2]
    active = weights > 0.0
    both = active[:, :, None] & active[:, None, :]
    hessian = np.where(both, gram * gram + _RIDGE_EYE, _EYE)
    # Slots empty in every row are identity rows: only the leading block needs solving.
    used = int(np.flatnonzero(active.any(axis=0)).max(initial=0)) + 1
    solution = np.zeros_like(weights)
    solution[:, :used] = solve_symmetric_positive(
        hessian[:, :used, :used], active[:, :used].astype(np.float64)
    )
    direction = weights - solution / solution.sum(axis=1, keepdims=True)
    shrinking = direction < 0.0
    limit = np.where(shrinking, weights, np.inf) / np.where(shrinking, -direction, 1.0)
    step = np.minimum(limit.min(axis=1), 1.0)
    step[frozen] = 0.0
    weights = weights + step[:, None] * direction
    return np.where(weights > DROP_WEIGHT, weights, 0.0)


def solve_symmetric_positive(matrices: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve ``matrices @ y = rhs`` for symmetric positive definite ``(k, n, n)`` (the
    Newton matrices: Schur products of Gram matrices plus a ridge, identity rows for the
    empty slots) by Gaussian elimination without pivoting, in a fixed order.

    Why not ``np.linalg.solve``: LAPACK's blocked LU rounds differently from any loop the
    compiled kernel can run, and a point set with an exact symmetry (a regular polygon)
    has exact ties between candidate points that the last bit then breaks one way in one
    backend and the other way in the other, giving two different (mirrored) ellipses.
    Without pivoting the elimination is stable for positive definite matrices; the
    kernel (:func:`zcbf_gym.perception.kernels.ellipse`) runs the same operations, and
    skipping the identity rows there changes no bit (they subtract exact zeros).
    """
    work = matrices.copy()
    solution = rhs.copy()
    n = work.shape[1]
    for j in range(n - 1):
        factor = work[:, j + 1 :, j] / work[:, j, j, None]
        work[:, j + 1 :, j + 1 :] -= factor[:, :, None] * work[:, None, j, j + 1 :]
        solution[:, j + 1 :] -= factor * solution[:, j, None]
    for j in range(n - 1, -1, -1):
        solution[:, j] /= work[:, j, j]
        solution[:, :j] -= work[:, :j, j] * solution[:, j, None]
    return solution


# Feature (x^2, 2xy, y^2, 2x, 2y, 1) = factor * lifted[first] * lifted[second].
_FEATURE_FIRST = np.array([0, 0, 1, 0, 1, 2])
_FEATURE_SECOND = np.array([0, 1, 1, 2, 2, 2])
_FEATURE_FACTOR = np.array([1.0, 2.0, 1.0, 2.0, 2.0, 1.0])
_EYE = np.eye(SUPPORT_SLOTS)
_RIDGE_EYE = NEWTON_RIDGE * _EYE
# Moment entries (00, 01, 11, 02, 12, 22) from raw moments (x^2, 2xy, y^2, 2x, 2y, 1), and
# their symmetric 3x3 (row-major) layout.
_FEATURE_TO_MOMENT = np.array([1.0, 0.5, 1.0, 0.5, 0.5, 1.0])
_MOMENT_RIDGE = 1e-13 * np.array([1.0, 0.0, 1.0, 0.0, 0.0, 1.0])
_UPPER_TO_SYMMETRIC = np.array([0, 1, 3, 1, 2, 4, 3, 4, 5])
# Cofactor (i) = entry A(i) * entry B(i) - entry C(i) * entry D(i), in the same order.
_COFACTOR_A = np.array([2, 3, 0, 1, 1, 0])
_COFACTOR_B = np.array([5, 4, 5, 4, 3, 2])
_COFACTOR_C = np.array([4, 1, 3, 3, 0, 1])
_COFACTOR_D = np.array([4, 5, 3, 2, 4, 1])


def todd_yildirim(
    lifted: np.ndarray, weights: np.ndarray, tolerance: float, max_iterations: int
) -> tuple[np.ndarray, int]:
    """Batched Khachiyan iteration with away steps (Todd & Yildirim 2007, WA-TY).

    Each iteration moves, per cluster, weight toward the point with the largest ``M``
    (the textbook step) or away from the support point with the smallest ``M``, whichever
    violates optimality more; both with the exact line search of ``log det X``. ``X^{-1}``
    and all ``M_j`` follow from rank-one updates. ``lifted`` is ``(k, w, 3)``; returns the
    weights ``(k, w)`` and the iterations run.
    """
    k = lifted.shape[0]
    rows = np.arange(k)
    weights = weights.copy()
    inverse, values = _inverse_and_values(lifted, weights)
    threshold = 3.0 + 2.0 * tolerance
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


def textbook_khachiyan(lifted: np.ndarray, tolerance: float, max_iterations: int) -> np.ndarray:
    """Khachiyan's original iteration on one cluster's lifted points ``(n, 3)``: uniform
    start, toward steps only, ``X`` rebuilt and inverted every iteration."""
    n = lifted.shape[0]
    weights = np.full(n, 1.0 / n)
    threshold = 3.0 + 2.0 * tolerance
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


def textbook_weights(
    lifted: np.ndarray, counts: np.ndarray, tolerance: float, max_iterations: int
) -> np.ndarray:
    """:func:`textbook_khachiyan` on each padded cluster's real points and its two extra
    columns (virtual points or copies), one cluster after another; weights ``(k, w)``."""
    k, width, _ = lifted.shape
    weights = np.zeros((k, width))
    for i in range(k):
        columns = np.r_[0 : counts[i], width - 2, width - 1]
        weights[i, columns] = textbook_khachiyan(lifted[i, columns], tolerance, max_iterations)
    return weights


def eigen_2x2(
    xx: np.ndarray, xy: np.ndarray, yy: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eigenvalues ``larger >= smaller`` and the angle in (-pi/2, pi/2] of the larger's
    eigenvector, of the symmetric 2x2 matrices ``[[xx, xy], [xy, yy]]``."""
    mean = 0.5 * (xx + yy)
    radius = np.hypot(0.5 * (xx - yy), xy)
    larger = mean + radius
    determinant = xx * yy - xy * xy
    # det / larger avoids the cancellation of mean - radius for thin ellipses.
    smaller = np.where(larger > 0.0, determinant / np.where(larger > 0.0, larger, 1.0), 0.0)
    theta = 0.5 * np.arctan2(2.0 * xy, xx - yy)
    theta = np.where(theta <= -0.5 * np.pi, theta + np.pi, theta)
    return larger, smaller, theta
