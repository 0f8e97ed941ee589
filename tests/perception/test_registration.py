"""Point-to-line registration of track points between scans (velocity measurement)."""

from __future__ import annotations

import itertools

import numpy as np

from zcbf_gym.perception.registration import (
    outline_normals,
    register_onto_scans,
    register_translations,
    translation_covariance,
)


def _polyline(corners: np.ndarray, spacing: float, offset: float = 0.0) -> np.ndarray:
    """Points every ``spacing`` [m] along the polyline, starting ``offset`` in."""
    out = []
    for a, b in itertools.pairwise(corners):
        length = np.hypot(*(b - a))
        s = np.arange(offset, length, spacing)
        out.append(a + s[:, None] / length * (b - a))
    return np.concatenate(out)


def _register(
    previous: np.ndarray,
    current: np.ndarray,
    initial: tuple[float, float] = (0.0, 0.0),
    std: float = 0.01,
) -> tuple[np.ndarray, np.ndarray, bool]:
    labels = np.zeros(previous.shape[0], dtype=np.int64)
    normals, ends, chords = outline_normals(previous, labels)
    zeros_c = np.zeros(current.shape[0], dtype=np.int64)
    translation, info, noise, valid = register_translations(
        current, zeros_c, previous, labels, normals, ends, chords, np.array([initial])
    )
    return translation[0], translation_covariance(info, noise, std)[0], valid[0]


def test_outline_normals_are_unit_and_perpendicular_on_a_square_corner() -> None:
    points = _polyline(np.array([[0.0, 1.0], [0.0, 0.0], [1.0, 0.0]]), 0.1)
    normals, ends, chords = outline_normals(points, np.zeros(len(points), dtype=np.int64))
    np.testing.assert_allclose(np.hypot(*normals.T), 1.0)
    assert ends.tolist() == [True] + [False] * (len(points) - 2) + [True]
    on_x_face = points[:, 1] == 0.0
    away = np.abs(points[:, 0]) > 0.25  # farther than the chord reach from the corner
    np.testing.assert_allclose(np.abs(normals[on_x_face & away, 1]), 1.0, atol=1e-12)
    interior = ~ends & (np.hypot(*points.T) > 0.25) & (np.abs(points).max(axis=1) < 0.75)
    np.testing.assert_allclose(chords[interior], 0.4, atol=1e-9)


def test_corner_translation_is_recovered_from_resampled_points() -> None:
    corners = np.array([[0.0, 1.0], [0.0, 0.0], [1.2, 0.0]])
    shift = np.array([0.03, -0.02])
    previous = _polyline(corners, 0.05)
    current = _polyline(corners + shift, 0.05, offset=0.021)  # other beams hit the faces
    translation, covariance, valid = _register(previous, current)
    assert valid
    np.testing.assert_allclose(translation, shift, atol=1e-3)
    assert np.all(np.linalg.eigvalsh(covariance) < 1e-4)


def test_flat_face_sliding_along_itself_is_unobservable_along_it() -> None:
    rng = np.random.default_rng(0)
    line = np.array([[0.0, 0.0], [1.0, 0.0]])
    previous = _polyline(line, 0.04) + rng.normal(scale=0.01, size=(25, 2)) * [0, 1]
    current = _polyline(line + np.array([0.1, 0.02]), 0.04, offset=0.013)
    current[:, 1] += rng.normal(scale=0.01, size=current.shape[0])
    translation, covariance, valid = _register(previous, current)
    assert valid
    assert abs(translation[1] - 0.02) < 0.01  # the normal component is measured
    # ... the tangential one is not, and the covariance says so despite noisy normals.
    assert covariance[0, 0] > 100 * covariance[1, 1]
    # At the regularisation cap: std / sqrt(eps) = 0.1 m, i.e. 1 m/s over one scan period.
    assert np.sqrt(covariance[0, 0]) > 0.09


def test_groups_are_registered_independently_in_one_batch() -> None:
    arc = np.linspace(-1.2, 1.2, 20)
    circle = 0.2 * np.column_stack((np.cos(arc), np.sin(arc)))
    centers = np.array([[1.0, 0.0], [1.0, 0.45]])  # close enough to confuse a shared tree
    shifts = np.array([[0.02, 0.01], [-0.03, 0.02]])
    previous = np.concatenate([c + circle for c in centers])
    current = np.concatenate([c + s + circle[::-1] for c, s in zip(centers, shifts, strict=True)])
    groups = np.repeat([0, 1], 20)
    normals, ends, chords = outline_normals(previous, groups)
    translation, _, _, valid = register_translations(
        current, groups, previous, groups, normals, ends, chords, np.zeros((2, 2))
    )
    assert valid.all()
    np.testing.assert_allclose(translation, shifts, atol=2e-3)
    for g in (0, 1):
        alone = _register(previous[groups == g], current[groups == g])[0]
        np.testing.assert_allclose(translation[g], alone, atol=1e-12)


def test_noisy_arc_errors_are_consistent_with_the_covariance() -> None:
    rng = np.random.default_rng(1)
    normalised = []
    for _ in range(200):
        phi = np.linspace(-1.0, 1.0, 18) + rng.uniform(-0.05, 0.05)
        shift = rng.uniform(-0.04, 0.04, size=2)
        previous = 0.25 * np.column_stack((np.cos(phi), np.sin(phi)))
        current = previous + shift
        previous = previous * (1 + rng.normal(scale=0.01 / 0.25, size=(18, 1)))
        current = current + rng.normal(scale=0.01, size=(18, 1)) * (current - shift) / 0.25
        translation, covariance, valid = _register(previous, current, std=0.015)
        assert valid
        error = translation - shift
        normalised.append(error @ np.linalg.solve(covariance, error))
    # Chi-square with 2 degrees of freedom has mean 2; the covariance is not optimistic.
    assert np.mean(normalised) < 3.0


def test_too_few_matched_points_is_invalid() -> None:
    previous = np.array([[0.0, 0.0], [0.05, 0.0], [0.1, 0.0], [0.15, 0.0]])
    shifted = previous + np.array([0.0, 0.01])
    _, _, valid = _register(previous, shifted, initial=(0.0, 0.005))
    assert not valid


def test_closed_form_uncertainty_matches_eigh() -> None:
    rng = np.random.default_rng(3)
    normals = rng.normal(size=(40, 12, 2))
    normals /= np.linalg.norm(normals, axis=2, keepdims=True)
    information = np.einsum("kpi,kpj->kij", normals, normals)
    noise = rng.uniform(0.0, 30.0, size=40)
    eigenvalues, eigenvectors = np.linalg.eigh(information)
    useful = np.maximum(eigenvalues - 0.015**2 * noise[:, None], 0.0)
    expected = np.einsum("kij,kj,klj->kil", eigenvectors, 0.015**2 / (useful + 1e-2), eigenvectors)
    np.testing.assert_allclose(translation_covariance(information, noise, 0.015), expected)


def test_whole_scan_registration_ignores_how_a_static_wall_was_chunked() -> None:
    # The same 2 m wall in both scans, seen by different beams and cut into chunks at
    # different places (and a post nearby): registered onto the whole previous scan, every
    # chunk stays put across the wall.
    rng = np.random.default_rng(4)
    wall_then = _polyline(np.array([[0.0, 1.0], [2.0, 1.0]]), 0.03)
    wall_now = _polyline(np.array([[0.0, 1.0], [2.0, 1.0]]), 0.03, offset=0.013)
    post = 0.1 * np.column_stack((np.cos(np.arange(8)), np.sin(np.arange(8)))) + [1.0, 0.5]
    previous = np.concatenate((wall_then, post)) + rng.normal(0, 0.003, (len(wall_then) + 8, 2))
    previous_labels = np.concatenate((np.repeat([0, 1], [30, len(wall_then) - 30]), [2] * 8))
    current = wall_now + rng.normal(0, 0.003, wall_now.shape)
    current_group = np.repeat([0, 1, 2], [20, 20, len(wall_now) - 40])
    outline = outline_normals(previous, previous_labels)
    translation, covariance, information, valid = register_onto_scans(
        current,
        current_group,
        [(previous, previous_labels, outline)],
        np.zeros(3, dtype=np.int64),
        np.zeros((3, 2)),
        gate=0.1,
        residual_std=0.01,
    )
    assert valid.all()
    np.testing.assert_allclose(translation[:, 1], 0.0, atol=0.003)
    # Along the wall: (next to) no information, a large variance.
    assert np.all(information[:, 0, 0] < 1e-4 * information[:, 1, 1])
    assert np.all(covariance[:, 0, 0] > 100 * covariance[:, 1, 1])


def test_moved_arc_is_recovered_on_the_whole_scan_and_the_final_gate_drops_strays() -> None:
    phi = np.linspace(-1.0, 1.0, 20)
    arc = 0.25 * np.column_stack((np.cos(phi), np.sin(phi))) + [2.0, 0.0]
    wall = _polyline(np.array([[1.0, -1.0], [1.0, 1.0]]), 0.03)
    previous = np.concatenate((arc, wall))
    labels = np.repeat([0, 1], [len(arc), len(wall)])
    shift = np.array([0.03, 0.012])
    # Group 0: the arc moved; group 1: the wall still, with 5 stray points 6 cm off it
    # (a person brushing past).
    stray = wall[20:25] + np.array([0.06, 0.0])
    current = np.concatenate((arc + shift, wall[:40], stray))
    group = np.repeat([0, 1], [len(arc), 45])
    outline = outline_normals(previous, labels)
    args = ([(previous, labels, outline)], np.zeros(2, dtype=np.int64), np.zeros((2, 2)))
    translation, _, _, valid = register_onto_scans(
        current, group, *args, gate=0.1, residual_std=0.01
    )
    assert valid.all()
    np.testing.assert_allclose(translation[0], shift, atol=0.004)
    assert abs(translation[1, 0]) < 0.002
    # Without the final gate the strays pull the wall off by about 5/45 of 6 cm.
    loose, *_ = register_translations(
        current,
        group,
        previous,
        np.zeros(len(previous), dtype=np.int64),
        *outline,
        np.zeros((2, 2)),
        group_reference=np.zeros(2, dtype=np.int64),
    )
    assert abs(loose[1, 0]) > 0.004


def _walked_chord_ends(labels: np.ndarray, reach: int) -> tuple[np.ndarray, np.ndarray]:
    """The chord ends walked out beam by beam while the neighbours stay in the cluster."""
    m = len(labels)
    low, high = np.arange(m), np.arange(m)
    for i in range(m):
        while high[i] + 1 < m and high[i] - i < reach and labels[high[i] + 1] == labels[i]:
            high[i] += 1
        while low[i] > 0 and i - low[i] < reach and labels[low[i] - 1] == labels[i]:
            low[i] -= 1
    return low, high


def test_outline_chords_reach_along_unbroken_same_cluster_runs() -> None:
    rng = np.random.default_rng(7)
    for m, reach in itertools.product([0, 1, 2, 3, 9, 40], [1, 2, 3]):
        points = rng.normal(size=(m, 2))
        labels = np.sort(rng.integers(-1, 4, size=m)) if m % 2 else rng.integers(-1, 3, size=m)
        normals, ends, chords = outline_normals(points, labels, reach)
        low, high = _walked_chord_ends(labels, reach)
        np.testing.assert_array_equal(ends, (low == np.arange(m)) | (high == np.arange(m)))
        tangent = points[high] - points[low]
        np.testing.assert_allclose(chords, np.hypot(*tangent.T), atol=1e-15)
        moving = chords > 0
        np.testing.assert_allclose(
            np.einsum("pi,pi->p", normals[moving], tangent[moving]), 0.0, atol=1e-12
        )
