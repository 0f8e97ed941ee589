"""Compiled batched Kalman predict and update of the dynamic tracks (step 5).

The numpy reference is :mod:`zcbf_gym.perception.kalman` (itself checked against
``filterpy``); these kernels run the same equations row by row, in place on the state
``x (n, 9)`` and covariance ``P (n, 9, 9)`` of the whole track table, so that one call
predicts (or updates) every dynamic track without gathering and scattering rows. Why by
hand: the matrices are 9x9 and at most 7x7, where numpy's per-call overhead (a dozen
calls per update) costs far more than the arithmetic. Every product runs row by row as
``out[r, :] += a[r, m] * B[m, :]`` skipping the zeros of ``a`` (``F``, ``H`` and ``I - K H``
are mostly zeros; with finite values a skipped zero term changes no bit), which measured
1.2-2x faster than inner-product loops. The state size is read from the arrays, not a
compile-time constant: the constant let LLVM unroll every loop and doubled the compile
time (21 vs 10 s on the loaded machine) for 20 % less run time. Same formulas as the reference:
``F P F' + Q``; gain ``P H' S^-1`` with ``S^-1`` by Gauss-Jordan elimination with partial
pivoting (as LAPACK's LU that ``np.linalg.inv`` uses); Joseph-form covariance
``(I - K H) P (I - K H)' + K R K'``. ``tests/perception/kernels/test_kalman.py`` checks
them against the reference to 1e-12 and against ``filterpy``.
"""

from __future__ import annotations

import math

import numpy as np

from zcbf_gym.common.jit import kernel

_HALF_PI = 0.5 * math.pi


@kernel
def wrap_half_pi(angle: float) -> float:
    """``angle`` [rad] wrapped to ``(-pi/2, pi/2]``, as :func:`kalman.wrap_half_pi`."""
    return _HALF_PI - np.mod(_HALF_PI - angle, math.pi)


@kernel
def _product(A: np.ndarray, B: np.ndarray, out: np.ndarray, n: int, k: int, m: int) -> None:
    """``out[:n, :m] = A[:n, :k] @ B[:k, :m]``, skipping the zeros of ``A``."""
    for r in range(n):
        for c in range(m):
            out[r, c] = 0.0
        for j in range(k):
            a = A[r, j]
            if a != 0.0:
                for c in range(m):
                    out[r, c] += a * B[j, c]


@kernel
def _transpose(A: np.ndarray, out: np.ndarray, n: int, m: int) -> None:
    """``out[:m, :n] = A[:n, :m].T``."""
    for r in range(n):
        for c in range(m):
            out[c, r] = A[r, c]


@kernel
def predict_rows(
    x: np.ndarray,
    P: np.ndarray,
    rows: np.ndarray,
    F: np.ndarray,
    Q: np.ndarray,
    centers: np.ndarray,
) -> np.ndarray:
    """Predict the tracks ``rows (r,) int`` in place; return their centre shifts (r, 2)
    and add them to ``centers[rows, :2]`` unless ``centers`` is empty."""
    dim = x.shape[1]
    shifts = np.empty((rows.shape[0], 2))
    FT = np.empty((dim, dim))
    _transpose(F, FT, dim, dim)
    FP = np.empty((dim, dim))
    state = np.empty(dim)
    for k in range(rows.shape[0]):
        i = rows[k]
        for r in range(dim):
            total = 0.0
            for c in range(dim):
                a = F[r, c]
                if a != 0.0:
                    total += x[i, c] * a
            state[r] = total
        shifts[k, 0] = state[0] - x[i, 0]
        shifts[k, 1] = state[1] - x[i, 1]
        if centers.shape[0]:
            centers[i, 0] += shifts[k, 0]
            centers[i, 1] += shifts[k, 1]
        for r in range(dim):
            x[i, r] = state[r]
        _product(F, P[i], FP, dim, dim, dim)
        _product(FP, FT, P[i], dim, dim, dim)
        for r in range(dim):
            for c in range(dim):
                P[i, r, c] += Q[r, c]
    return shifts


@kernel
def horizon_ellipses(
    ellipses: np.ndarray, is_dynamic: np.ndarray, x: np.ndarray, F: np.ndarray, steps: int
) -> np.ndarray:
    """``(n, steps, 5)``: the ``ellipses`` after ``1..steps`` predict steps ``F``, dynamic
    rows moved by their states' centre displacement, static rows held (the state is not
    changed); as ``TrackTable.predict``."""
    n, dim = x.shape[0], x.shape[1]
    out = np.empty((n, steps, 5))
    state = np.empty(dim)
    previous = np.empty(dim)
    for i in range(n):
        for k in range(steps):
            for c in range(5):
                out[i, k, c] = ellipses[i, c]
        if not is_dynamic[i]:
            continue
        for c in range(dim):
            state[c] = x[i, c]
        for k in range(steps):
            for c in range(dim):
                previous[c] = state[c]
            for r in range(dim):
                total = 0.0
                for c in range(dim):
                    a = F[r, c]
                    if a != 0.0:
                        total += previous[c] * a
                state[r] = total
            out[i, k, 0] += state[0] - x[i, 0]
            out[i, k, 1] += state[1] - x[i, 1]
    return out


@kernel
def _invert(S: np.ndarray, inverse: np.ndarray, d: int) -> None:
    """``inverse[:d, :d] = S[:d, :d]^-1`` for a small well-conditioned matrix (``S`` is
    overwritten)."""
    for r in range(d):
        for c in range(d):
            inverse[r, c] = 1.0 if r == c else 0.0
    for col in range(d):
        pivot = col
        for r in range(col + 1, d):
            if abs(S[r, col]) > abs(S[pivot, col]):
                pivot = r
        if pivot != col:
            for c in range(d):
                S[col, c], S[pivot, c] = S[pivot, c], S[col, c]
                inverse[col, c], inverse[pivot, c] = inverse[pivot, c], inverse[col, c]
        scale = 1.0 / S[col, col]
        for c in range(d):
            S[col, c] *= scale
            inverse[col, c] *= scale
        for r in range(d):
            if r != col:
                factor = S[r, col]
                if factor != 0.0:
                    for c in range(d):
                        S[r, c] -= factor * S[col, c]
                        inverse[r, c] -= factor * inverse[col, c]


@kernel
def _align(z: np.ndarray, x: np.ndarray, variances: np.ndarray, out: np.ndarray) -> None:
    """``out (5,)``: the form of ellipse ``z`` closest to the state ``x`` (as
    :func:`kalman.align_to_prediction` for one row)."""
    pa, pb, ptheta = x[6], x[7], x[8]
    angle0 = ptheta + wrap_half_pi(z[4] - ptheta)
    angle1 = ptheta + wrap_half_pi((z[4] + _HALF_PI) - ptheta)
    cost0 = (z[2] - pa) ** 2 / variances[2] + (z[3] - pb) ** 2 / variances[3]
    cost0 = cost0 + (angle0 - ptheta) ** 2 / variances[4]
    cost1 = (z[3] - pa) ** 2 / variances[2] + (z[2] - pb) ** 2 / variances[3]
    cost1 = cost1 + (angle1 - ptheta) ** 2 / variances[4]
    out[0], out[1] = z[0], z[1]
    if cost1 < cost0:
        out[2], out[3], out[4] = z[3], z[2], angle1
    else:
        out[2], out[3], out[4] = z[2], z[3], angle0


@kernel
def update_rows(
    x: np.ndarray,
    P: np.ndarray,
    rows: np.ndarray,
    ellipses: np.ndarray,
    velocity: np.ndarray,
    velocity_covariance: np.ndarray,
    use_velocity: np.ndarray,
    H7: np.ndarray,
    center_std: float,
    shape_std: float,
    angle_std: float,
) -> None:
    """Kalman update of ``rows (r,)`` in place with the measured ellipses ``(r, 5)`` and,
    where ``use_velocity (r,)``, the velocities ``(r, 2)`` [m/s] with covariances
    ``(r, 2, 2)`` and the 7-row model ``H7``; theta wrapped to ``(-pi/2, pi/2]`` after."""
    dim = x.shape[1]
    variances = np.empty(5)
    variances[0] = variances[1] = center_std * center_std
    variances[2] = variances[3] = shape_std * shape_std
    z = np.empty(7)
    H = np.zeros((7, dim))
    R = np.zeros((7, 7))
    # Scratch of the largest measurement, allocated once per batch: (9, 7) P H', K, K R;
    # (7, 9) H', K'; (9, 9) I - K H, its transpose, (I - K H) P; (7, 7) S, S^-1.
    tall = np.empty((3, dim, 7))
    wide = np.empty((2, dim, dim))
    square = np.empty((3, dim, dim))
    small = np.empty((2, 7, 7))
    y = np.empty(7)
    for k in range(rows.shape[0]):
        i = rows[k]
        gap = max(abs(ellipses[k, 2] - ellipses[k, 3]), 1e-6)
        variances[4] = angle_std**2 + (shape_std / gap) ** 2
        _align(ellipses[k], x[i], variances, z)
        d = 7 if use_velocity[k] else 5
        for r in range(7):
            for c in range(7):
                R[r, c] = 0.0
            for c in range(dim):
                H[r, c] = H7[r, c] if d == 7 else 0.0
        if d == 5:
            H[0, 0] = H[1, 1] = H[2, 6] = H[3, 7] = H[4, 8] = 1.0
        for m in range(5):
            R[m, m] = variances[m]
        if d == 7:
            z[5], z[6] = velocity[k, 0], velocity[k, 1]
            for r in range(2):
                for c in range(2):
                    R[5 + r, 5 + c] = velocity_covariance[k, r, c]
        _update_one(x[i], P[i], d, z, H, R, tall, wide, square, small, y)
        x[i, 8] = wrap_half_pi(x[i, 8])


@kernel
def _update_one(
    x: np.ndarray,
    P: np.ndarray,
    d: int,
    z: np.ndarray,
    H: np.ndarray,
    R: np.ndarray,
    tall: np.ndarray,
    wide: np.ndarray,
    square: np.ndarray,
    small: np.ndarray,
    y: np.ndarray,
) -> None:
    """One track's dense update of ``x (9,)``, ``P (9, 9)`` in place with the first ``d``
    entries of ``z (7,)`` and rows of ``H (7, 9)``, ``R (7, 7)``; the rest is scratch
    (see :func:`update_rows`)."""
    dim = x.shape[0]
    PHT, K, KR = tall[0], tall[1], tall[2]
    HT, KT = wide[0], wide[1]
    A, AT, AP = square[0], square[1], square[2]
    S, S_inv = small[0], small[1]
    for r in range(d):
        total = 0.0
        for c in range(dim):
            a = H[r, c]
            if a != 0.0:
                total += a * x[c]
        y[r] = z[r] - total
    _transpose(H, HT, d, dim)
    _product(P, HT, PHT, dim, dim, d)
    _product(H, PHT, S, d, dim, d)
    for r in range(d):
        for c in range(d):
            S[r, c] += R[r, c]
    _invert(S, S_inv, d)
    _product(PHT, S_inv, K, dim, d, d)
    for r in range(dim):
        total = 0.0
        for m in range(d):
            total += K[r, m] * y[m]
        x[r] += total
    _product(K, H, A, dim, d, dim)
    for r in range(dim):
        for c in range(dim):
            A[r, c] = (1.0 if r == c else 0.0) - A[r, c]
    _product(A, P, AP, dim, dim, dim)
    _transpose(A, AT, dim, dim)
    _product(AP, AT, P, dim, dim, dim)
    _product(K, R, KR, dim, d, d)
    _transpose(K, KT, dim, d)
    # P += K R K' (the Joseph form's second term), row by row like the products.
    for r in range(dim):
        for m in range(d):
            a = KR[r, m]
            if a != 0.0:
                for c in range(dim):
                    P[r, c] += a * KT[m, c]
