"""Displacement of tracked obstacles between two scans by point-to-line registration.

Why: the centre of a minimum bounding ellipse of a partly seen obstacle jitters and
shifts as faces appear and vanish (an arc's ellipse sits towards the viewer, a box's
jumps when a second face comes into view), so velocities differenced from ellipse
centres carry several cm/s of error. The points themselves do not shift: registering an
obstacle's points onto its outline in the previous scan measures how far the *surface*
moved. It is a Gauss-Newton fit of one translation per track (ICP with point-to-line
residuals): each current point, shifted back by the estimate, is matched to its nearest
previous point of the same track (one :class:`scipy.spatial.cKDTree` over all tracks,
kept apart by a large per-track offset, one query per iteration), and the residual is
its distance along that point's outline normal (from the neighbouring beams). Matches at
the ends of the previous outline (faces coming into view) and residuals larger than
``gate`` are ignored.

The fit constrains only the directions in which the outline has normals: for a flat face
sliding along itself the tangential component is not observable. The returned
covariance says so -- ``std^2 (sum n n^T + eps I)^-1`` -- and the Kalman filter weighs
the measurement accordingly (along a flat face it all but ignores it).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

_TRACK_OFFSET = 1.0e6  # [m]: keeps the tracks' points apart in one tree
_REGULARISATION = 1e-2  # eps [-], relative to one point's unit-normal information
#: Unit-normal equivalents ``sum (n . e)^2`` below which direction ``e`` counts as not
#: measured in the returned information (not in the covariance).
MIN_DIRECTION_NORMALS = 1.0


def outline_normals(
    points: np.ndarray, labels: np.ndarray, reach: int = 2
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit outline normals ``(m, 2)`` of beam-ordered points, outline ends, chord lengths.

    The tangent at a point is the chord between its farthest beam-order neighbours of the
    same cluster up to ``reach`` beams away on either side (one-sided at the ends): a
    longer chord averages the range noise out of the direction (a normal's angular
    variance is ``~2 sigma^2 / chord^2``). ``ends (m,)`` marks points without a neighbour
    on both sides; ``chords (m,)`` [m] are the chord lengths.
    """
    m = points.shape[0]
    # same[j]: beams j and j + 1 are of one cluster, padded with False on both sides so
    # that the runs stop at the ends; a run of ``step`` same-cluster neighbours extends
    # the chord by one beam (the same as walking out beam by beam).
    same = np.zeros(m + 2 * reach, dtype=bool)
    same[reach : reach + m - 1] = labels[1:] == labels[:-1]
    ahead = same[reach : reach + m].copy()  # a neighbour 1 beam ahead
    behind = same[reach - 1 : reach - 1 + m].copy()  # a neighbour 1 beam behind
    ends = ~(ahead & behind)
    index = np.arange(m)
    high, low = index + ahead, index - behind
    for step in range(1, reach):
        ahead &= same[reach + step : reach + step + m]
        behind &= same[reach - 1 - step : reach - 1 - step + m]
        high += ahead
        low -= behind
    tangent = points[high] - points[low]
    chord = np.hypot(tangent[:, 0], tangent[:, 1])
    normal = np.column_stack((-tangent[:, 1], tangent[:, 0])) / np.maximum(chord, 1e-12)[:, None]
    return normal, ends, chord


def register_translations(
    current: np.ndarray,
    current_group: np.ndarray,
    previous: np.ndarray,
    previous_group: np.ndarray,
    previous_normals: np.ndarray,
    previous_ends: np.ndarray,
    previous_chords: np.ndarray,
    initial: np.ndarray,
    *,
    iterations: int = 2,
    gate: float = 0.1,
    min_points: int | np.ndarray = 6,
    group_reference: np.ndarray | None = None,
    final_gate: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Translation of each of ``k`` point groups from the previous scan to this one.

    Args:
        current: ``(p, 2)`` points of this scan [m], ``current_group (p,)`` their group
            (track) in ``0 .. k-1``.
        previous: ``(q, 2)`` points of the previous scan, ``previous_group (q,)``.
        previous_normals: ``(q, 2)`` unit outline normals of ``previous``;
            ``previous_ends (q,)`` marks outline ends (never matched) and
            ``previous_chords (q,)`` [m] are the chords the normals come from.
        initial: ``(k, 2)`` initial translations [m] (e.g. the predicted displacement).
        iterations: Gauss-Newton iterations (>= 1).
        gate: residuals [m] larger than this are ignored (> 0).
        min_points: fewest matched points for a valid estimate (or one per group).
        final_gate: residual gate [m] of the last iteration for the groups whose earlier
            steps moved them by less than it (``None``: ``gate`` throughout): a group that
            barely moved is on its outline, points still farther away belong to something
            else (a person next to a wall) and the tighter gate lets the majority of its
            points decide; a group that moved far keeps ``gate`` (its fit may not have
            converged yet).
        group_reference: ``(k,)`` for each group the label in ``previous_group`` of the
            points it may match (``None``: its own index, one point set per group).

    Returns:
        ``(translation (k, 2) [m], information (k, 2, 2) = sum n n^T [-], normal_noise
        (k,), valid (k,))``; ``normal_noise = sum 2 / chord^2`` [1/m^2] over the matched
        points, times the residual variance, is the share of ``information`` that noisy
        normals fake in any direction (see :func:`translation_covariance`).
    """
    table = _new_table(previous, previous_normals, previous_ends, previous_chords)
    if group_reference is None:
        group_reference = np.arange(initial.shape[0])
    n_blocks = int(group_reference.max(initial=0)) + 1
    if previous.shape[0]:
        n_blocks = max(n_blocks, int(previous_group.max()) + 1)
    return _register_table(
        current,
        current_group,
        table,
        np.asarray(previous_group, dtype=np.int64),
        n_blocks,
        initial,
        iterations=iterations,
        gate=gate,
        min_points=min_points,
        group_reference=group_reference,
        final_gate=final_gate,
    )


def reference_table(
    points: np.ndarray, labels: np.ndarray, outline: tuple[np.ndarray, np.ndarray, np.ndarray]
) -> np.ndarray:
    """What the registration reads of a reference scan's clustered points, ``(q, 13)``.

    Columns: outline normal x, y; point x, y; the per-point terms of the normal equations
    ``n_x^2, n_x n_y, n_y^2, n_x, n_y, 1, 2 / chord^2`` [1/m^2] (chords clipped at 1 mm;
    precomputed, so an ICP iteration gathers them in one index instead of forming them);
    1 where the point may be matched (not an outline end), else 0; and a scratch column
    (the point's group if matchable, else -1) that the registration fills in its own copy.
    Noise points (label -1) are left out. A scan is a reference for several later scans:
    :class:`~zcbf_gym.perception.surfaces.ScanSurface` keeps its table.

    Args:
        points: ``(m, 2)`` the scan's points (beam order), ``labels (m,)`` their clusters.
        outline: their :func:`outline_normals`.
    """
    return _new_table(points, *outline)[labels >= 0]


#: Columns of :func:`reference_table`.
TABLE_COLUMNS = 13
_TERMS = slice(4, 11)  # the 7 per-point terms, in the order of the per-group sums
_MATCHABLE = 11
_MATCH_GROUP = 12
_FIRST, _SECOND = np.array([0, 0, 1]), np.array([0, 1, 1])
_PLUS_MINUS = np.array([1.0, -1.0])


def _new_table(
    points: np.ndarray, normals: np.ndarray, ends: np.ndarray, chords: np.ndarray
) -> np.ndarray:
    table = np.empty((points.shape[0], TABLE_COLUMNS))
    table[:, 0:2] = normals
    table[:, 2:4] = points
    table[:, 4:7] = normals[:, _FIRST] * normals[:, _SECOND]  # n_x^2, n_x n_y, n_y^2
    table[:, 7:9] = normals
    table[:, 9] = 1.0
    table[:, 10] = 2.0 / np.maximum(chords, 1e-3) ** 2
    table[:, _MATCHABLE] = ~ends
    table[:, _MATCH_GROUP] = -1.0
    return table


def _register_table(
    current: np.ndarray,
    current_group: np.ndarray,
    table: np.ndarray,
    block: np.ndarray,
    n_blocks: int,
    initial: np.ndarray,
    *,
    iterations: int,
    gate: float,
    min_points: int | np.ndarray,
    group_reference: np.ndarray,
    final_gate: float | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`register_translations` on ``table`` (``(q, 13)`` :func:`reference_table`
    rows, a scratch copy: its last column is overwritten) whose points belong to the
    reference groups ``block (q,)`` in ``0 .. n_blocks - 1``."""
    k = initial.shape[0]
    translation = np.array(initial, dtype=np.float64, copy=True)
    information = np.zeros((k, 2, 2))
    q = table.shape[0]
    if k == 0 or current.shape[0] == 0 or q == 0:
        return translation, information, np.zeros(k), np.zeros(k, dtype=bool)
    target = group_reference[current_group]
    block_offset = _TRACK_OFFSET * np.arange(n_blocks)
    # No distance bound: a point whose block has no points gets a neighbour of another
    # block, which the group test below rejects.
    tree = cKDTree(
        np.column_stack((table[:, 2] + block_offset[block], table[:, 3])),
    )
    table[:, _MATCH_GROUP] = np.where(table[:, _MATCHABLE] != 0.0, block, -1)
    target_offset = np.zeros((current.shape[0], 2))
    target_offset[:, 0] = block_offset[target]
    shifted_current = current + target_offset
    # All per-group sums of one iteration in a single bincount: column j of group g at
    # g * 7 + j (n_x^2, n_x n_y, n_y^2, n_x r, n_y r, 1, 2 / chord^2).
    slots = (current_group[:, None] * 7 + np.arange(7)).ravel()
    point_gate: float | np.ndarray = gate
    sums = np.zeros((k, 7))
    for iteration in range(iterations):
        if iteration == iterations - 1 and final_gate is not None and iteration > 0:
            step = translation - initial
            small = np.einsum("ki,ki->k", step, step) <= final_gate**2
            point_gate = np.where(small, min(gate, final_gate), gate)[current_group]
        query = shifted_current - translation[current_group]
        matched = table[tree.query(query)[1]]
        normal = matched[:, 0:2]
        residual = np.einsum("pi,pi->p", query - matched[:, 2:4] - target_offset, normal)
        # The weight is 0 or 1, so multiplying the precomputed terms by it is exact.
        weight = (matched[:, _MATCH_GROUP] == target) & (np.abs(residual) <= point_gate)
        terms = matched[:, _TERMS] * weight[:, None]
        terms[:, 3:5] *= residual[:, None]
        sums = np.bincount(slots, terms.ravel(), 7 * k).reshape(k, 7)
        nxx, nxy, nyy = sums[:, 0], sums[:, 1], sums[:, 2]
        # Closed-form solve of the regularised 2x2 normal equations.
        axx, ayy = nxx + _REGULARISATION, nyy + _REGULARISATION
        determinant = axx * ayy - nxy * nxy
        translation[:, 0] += (ayy * sums[:, 3] - nxy * sums[:, 4]) / determinant
        translation[:, 1] += (axx * sums[:, 4] - nxy * sums[:, 3]) / determinant
    information[:, 0, 0], information[:, 0, 1] = sums[:, 0], sums[:, 1]
    information[:, 1, 0], information[:, 1, 1] = sums[:, 1], sums[:, 2]
    return translation, information, sums[:, 6], sums[:, 5] >= min_points


def register_onto_scans(
    current_points: np.ndarray,
    current_group: np.ndarray,
    references: list[tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]],
    group_reference: np.ndarray,
    initial: np.ndarray,
    *,
    gate: float,
    residual_std: float,
    min_points: int | np.ndarray = 6,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Translation of each of ``k`` point groups of this scan onto a whole earlier scan.

    Group ``g``'s points are registered onto every clustered point of reference scan
    ``group_reference[g]``, not only onto the points its track had there: the points of a
    static surface lie on that scan's outline whichever cluster or chunk they belonged to,
    so re-cut wall chunks, association swaps and faces shared between chunks do not
    register as motion. Points whose group is ``-1`` are left out.

    Args:
        current_points: ``(p, 2)`` this scan's points, ``current_group (p,)`` their group.
        references: ``(points (q, 2), labels (q,), outline)`` per reference scan, with
            ``outline`` its :func:`outline_normals`; noise points (label -1) are skipped.
        group_reference: ``(k,)`` index into ``references`` of each group's scan.
        initial: ``(k, 2)`` initial translations [m].
        gate: residual gate [m] of the registration.
        residual_std: standard deviation [m] of one point's residual.
        min_points: fewest matched points for a valid estimate, or ``(k,)`` one per group.

    Returns:
        ``(translation (k, 2) [m], covariance (k, 2, 2) [m^2], information (k, 2, 2)
        [1/m^2] (the inverse of the covariance without its regularisation, and zero in the
        directions fewer than :data:`MIN_DIRECTION_NORMALS` unit normals constrain),
        valid (k,))``.
    """
    tables = [reference_table(points, labels, outline) for points, labels, outline in references]
    return register_onto_tables(
        current_points,
        current_group,
        tables,
        group_reference,
        initial,
        gate=gate,
        residual_std=residual_std,
        min_points=min_points,
    )


def register_onto_tables(
    current_points: np.ndarray,
    current_group: np.ndarray,
    tables: list[np.ndarray],
    group_reference: np.ndarray,
    initial: np.ndarray,
    *,
    gate: float,
    residual_std: float,
    min_points: int | np.ndarray = 6,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`register_onto_scans` with each reference scan given by its
    :func:`reference_table` (kept with the scan, built once for all the scans it serves)."""
    table = np.concatenate(tables)
    block = np.repeat(np.arange(len(tables)), [part.shape[0] for part in tables])
    if current_group.min(initial=0) < 0:
        in_current = current_group >= 0
        current_points, current_group = current_points[in_current], current_group[in_current]
    translation, information, normal_noise, valid = _register_table(
        current_points,
        current_group,
        table,
        block,
        max(len(tables), int(group_reference.max(initial=0)) + 1),
        initial,
        iterations=2,
        gate=gate,
        min_points=min_points,
        group_reference=group_reference,
        final_gate=3.0 * residual_std,
    )
    covariance, clean = _uncertainty(information, normal_noise, residual_std)
    return translation, covariance, clean, valid


def translation_covariance(
    information: np.ndarray, normal_noise: np.ndarray, residual_std: float
) -> np.ndarray:
    """``(k, 2, 2)`` covariance [m^2] of registered translations.

    ``std^2 (sum n n^T - noise + eps I)^-1`` in the eigenbasis of ``sum n n^T``: noisy
    normals of a flat face spread ``sum n n^T`` by about ``std^2 * normal_noise`` in every
    direction, which would otherwise pass for information along the face; it is subtracted
    (clipped at zero), so along a flat face the covariance stays huge.

    Args:
        information: ``(k, 2, 2)`` ``sum n n^T`` of the matched points.
        normal_noise: ``(k,)`` ``sum 2 / chord^2`` [1/m^2] of the matched points.
        residual_std: standard deviation [m] of one point's residual.
    """
    return _uncertainty(information, normal_noise, residual_std)[0]


def _uncertainty(
    information: np.ndarray, normal_noise: np.ndarray, residual_std: float
) -> tuple[np.ndarray, np.ndarray]:
    """Covariance (:func:`translation_covariance`) and the information without the
    regularisation (``std^-2 (sum n n^T - noise)``, zero where below
    :data:`MIN_DIRECTION_NORMALS`), ``(k, 2, 2)`` each, from one closed-form 2x2 eigen-decomposition
    (``np.linalg.eigh`` costs more in call overhead than in arithmetic at this size)."""
    xx, xy, yy = information[:, 0, 0], information[:, 0, 1], information[:, 1, 1]
    difference = xx - yy
    mean = 0.5 * (xx + yy)
    radius = np.hypot(0.5 * difference, xy)
    angle = 0.5 * np.arctan2(2.0 * xy, difference)
    # Eigenvalues (larger, smaller) and the larger's unit eigenvector (c, s); x * -1 and
    # a + (-b) are exact, so these are mean + radius and mean - radius.
    eigenvalues = mean[:, None] + radius[:, None] * _PLUS_MINUS
    useful = np.maximum(eigenvalues - residual_std**2 * normal_noise[:, None], 0.0)
    # Both matrices at once: weights (2, k, 2), (variance, measured) x (larger, smaller).
    weights = np.empty((2, *useful.shape))
    np.divide(residual_std**2, useful + _REGULARISATION, out=weights[0])
    # A direction pinned by one or two points (a corner, the end of a wall chunk) is not
    # measured: their correspondences are the least reliable of the outline.
    np.divide(
        np.where(useful >= MIN_DIRECTION_NORMALS, useful, 0.0), residual_std**2, out=weights[1]
    )
    c, s = np.cos(angle), np.sin(angle)
    first, second = weights[..., 0], weights[..., 1]
    out = np.empty((2, information.shape[0], 2, 2))
    out[:, :, 0, 0] = first * c * c + second * s * s
    out[:, :, 1, 1] = first * s * s + second * c * c
    out[:, :, 0, 1] = out[:, :, 1, 0] = (first - second) * c * s
    return out[0], out[1]
