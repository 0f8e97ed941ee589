"""The active-set Newton method on one cluster, compiled (the core of the ellipse kernel).

Each function is the per-cluster loop of its numpy namesake in
:mod:`zcbf_gym.perception.ellipse_solvers`, with the same floating-point operations in the
same order, so that :mod:`zcbf_gym.perception.kernels.ellipse` and the numpy reference
agree bit for bit (see there why that needed a fixed order in the reference).
"""

from __future__ import annotations

import math

import numpy as np

from zcbf_gym.common.jit import kernel
from zcbf_gym.perception.ellipse_solvers import DROP_WEIGHT, NEWTON_RIDGE, SUPPORT_SLOTS

STATUS_CERTIFIED = 0
"""Exact ellipse: certified within the tolerance of the minimum area."""
STATUS_ITERATION_CAP = 1
"""The cluster ran out of rounds: its last certificate ellipse, rescaled to enclose."""
STATUS_EXACT_CAP = 2
"""Beyond ``max_exact`` clusters: the covariance ellipse, rescaled to enclose."""
STATUS_SOLVER_FAILURE = 3
"""The solver's ellipse was not finite: the covariance ellipse, rescaled to enclose."""

_MOMENT_RIDGE = 1e-13


@kernel
def moments_of(weights: np.ndarray, cand_features: np.ndarray, out: np.ndarray) -> None:
    """``u @ features`` over the slots."""
    for f in range(6):
        total = weights[0] * cand_features[0, f]
        for s in range(1, weights.shape[0]):
            total += weights[s] * cand_features[s, f]
        out[f] = total


@kernel
def inverse_moment(raw: np.ndarray, out: np.ndarray) -> None:
    """Upper triangle of ``X^{-1}`` (feature order), the closed-form adjugate of
    :func:`zcbf_gym.perception.ellipse_solvers.inverse_moment`, same operations."""
    e0, e1, e2 = raw[0] + _MOMENT_RIDGE, raw[1] * 0.5, raw[2] + _MOMENT_RIDGE
    e3, e4, e5 = raw[3] * 0.5, raw[4] * 0.5, raw[5] + _MOMENT_RIDGE
    out[0] = e2 * e5 - e4 * e4
    out[1] = e3 * e4 - e1 * e5
    out[2] = e0 * e5 - e3 * e3
    out[3] = e1 * e4 - e3 * e2
    out[4] = e1 * e3 - e0 * e4
    out[5] = e0 * e2 - e1 * e1
    det = e0 * out[0] + e1 * out[1] + e3 * out[3]
    det = max(det, 1e-300) if det == det else det
    for f in range(6):
        out[f] = out[f] / det


@kernel
def pairwise_sum8(values: np.ndarray) -> float:
    """The sum of eight values in numpy's pairwise order (``np.sum`` on a length-8 axis)."""
    return ((values[0] + values[1]) + (values[2] + values[3])) + (
        (values[4] + values[5]) + (values[6] + values[7])
    )


@kernel
def solve_cluster(
    xy: np.ndarray,
    features: np.ndarray,
    width: int,
    threshold: float,
    max_rounds: int,
    start_newton_steps: int,
    slot_columns: np.ndarray,
    slot_values: np.ndarray,
    cand_lifted: np.ndarray,
    cand_features: np.ndarray,
    moments: np.ndarray,
    hessian: np.ndarray,
) -> int:
    """The active-set Newton method on one cluster (see
    :func:`zcbf_gym.perception.ellipse_solvers.active_set_newton`) from the start in row 0
    of ``slot_columns, slot_values``: the raw moments of the final weights in
    ``moments[0]``; returns :data:`STATUS_CERTIFIED`, :data:`STATUS_ITERATION_CAP` or
    :data:`STATUS_SOLVER_FAILURE` (not finite). The scratch arrays are described in
    :func:`zcbf_gym.perception.kernels.ellipse.fit_ellipses`."""
    start, candidates = slot_columns[0], slot_columns[1]
    weights, result, inverse = slot_values[1], moments[0], moments[2]
    for s in range(SUPPORT_SLOTS):
        column = start[s]
        candidates[s] = column
        weights[s] = slot_values[0, s]
        cand_lifted[s, 0], cand_lifted[s, 1], cand_lifted[s, 2] = xy[column, 0], xy[column, 1], 1.0
        for f in range(6):
            cand_features[s, f] = features[column, f]
    for _ in range(start_newton_steps):
        if not _newton_step(
            cand_lifted, cand_features, slot_columns, slot_values, moments, hessian
        ):
            return STATUS_SOLVER_FAILURE
    rounds = 0
    while True:
        moments_of(weights, cand_features, result)
        inverse_moment(result, inverse)
        worst, largest = 0, -np.inf
        for c in range(width):
            value = features[c, 0] * inverse[0]
            for f in range(1, 6):
                value += features[c, f] * inverse[f]
            if value != value:
                return STATUS_SOLVER_FAILURE
            if value > largest:
                worst, largest = c, value
        if largest <= threshold:
            return STATUS_CERTIFIED
        if rounds == max_rounds:
            return STATUS_ITERATION_CAP
        rounds += 1
        slot = _enter(candidates, weights, worst, largest)
        candidates[slot] = worst
        cand_lifted[slot, 0], cand_lifted[slot, 1], cand_lifted[slot, 2] = (
            xy[worst, 0], xy[worst, 1], 1.0,
        )  # fmt: skip
        for f in range(6):
            cand_features[slot, f] = features[worst, f]
        if not _newton_step(
            cand_lifted, cand_features, slot_columns, slot_values, moments, hessian
        ):
            return STATUS_SOLVER_FAILURE


@kernel
def _enter(candidates: np.ndarray, weights: np.ndarray, worst: int, largest: float) -> int:
    """Khachiyan's step toward column ``worst`` (in place, exact line search): its own slot
    if it is a candidate, else the lightest slot (first one if tied). Returns the slot."""
    slot = -1
    for s in range(SUPPORT_SLOTS):
        if candidates[s] == worst:
            slot = s
            break
    kept = 0.0
    if slot >= 0:
        kept = weights[slot]
    else:
        slot = 0
        for s in range(1, SUPPORT_SLOTS):
            if weights[s] < weights[slot]:
                slot = s
    step = (largest - 3.0) / (3.0 * (largest - 1.0))
    weights[slot] = 0.0
    others = pairwise_sum8(weights)
    others = max(others, 1e-300) if others == others else others
    factor = (1.0 - step) * (1.0 - kept) / others
    for s in range(SUPPORT_SLOTS):
        weights[s] *= factor
    weights[slot] = (1.0 - step) * kept + step
    return slot


@kernel
def _newton_step(
    cand_lifted: np.ndarray,
    cand_features: np.ndarray,
    slot_columns: np.ndarray,
    slot_values: np.ndarray,
    moments: np.ndarray,
    hessian: np.ndarray,
) -> bool:
    """One Newton step of ``log det X(u)`` on the face ``u > 0`` of the weights
    ``slot_values[1]``, cut by the ratio test (in place); False if it is not finite."""
    active = slot_columns[2]
    weights, solution, full = slot_values[1], slot_values[2], slot_values[3]
    raw, inverse = moments[1], moments[2]
    moments_of(weights, cand_features, raw)
    inverse_moment(raw, inverse)
    i0, i1, i2, i3, i4, i5 = inverse[0], inverse[1], inverse[2], inverse[3], inverse[4], inverse[5]
    n_active = 0
    for s in range(SUPPORT_SLOTS):
        if weights[s] > 0.0:
            active[n_active] = s
            n_active += 1
    for a in range(n_active):
        x, y, one = cand_lifted[active[a], 0], cand_lifted[active[a], 1], cand_lifted[active[a], 2]
        t0 = x * i0 + y * i1 + one * i3
        t1 = x * i1 + y * i2 + one * i4
        t2 = x * i3 + y * i4 + one * i5
        for b in range(n_active):
            lifted = cand_lifted[active[b]]
            gram = t0 * lifted[0] + t1 * lifted[1] + t2 * lifted[2]
            hessian[a, b] = gram * gram + (NEWTON_RIDGE if a == b else 0.0)
    if not solve_ones(hessian, n_active, solution):
        return False
    for s in range(SUPPORT_SLOTS):
        full[s] = 0.0
    for a in range(n_active):
        full[active[a]] = solution[a]
    total = pairwise_sum8(full)
    step = 1.0
    for s in range(SUPPORT_SLOTS):
        full[s] = weights[s] - full[s] / total
        if full[s] < 0.0:
            step = min(step, weights[s] / -full[s])
    if not (math.isfinite(step) and math.isfinite(total)):
        return False
    for s in range(SUPPORT_SLOTS):
        value = weights[s] + step * full[s]
        weights[s] = value if value > DROP_WEIGHT else 0.0
    return True


@kernel
def solve_ones(matrix: np.ndarray, n: int, solution: np.ndarray) -> bool:
    """Solve ``matrix[:n, :n] y = 1`` (symmetric positive definite) in place by the
    elimination of :func:`zcbf_gym.perception.ellipse_solvers.solve_symmetric_positive`,
    same operations in the same order; False if a pivot is not positive and finite."""
    for j in range(n):
        solution[j] = 1.0
    for j in range(n):
        pivot = matrix[j, j]
        if not (pivot > 0.0 and math.isfinite(pivot)):
            return False
        for r in range(j + 1, n):
            factor = matrix[r, j] / pivot
            for c in range(j + 1, n):
                matrix[r, c] -= factor * matrix[j, c]
            solution[r] -= factor * solution[j]
    for j in range(n - 1, -1, -1):
        solution[j] /= matrix[j, j]
        for r in range(j):
            solution[r] -= matrix[r, j] * solution[j]
    return True
