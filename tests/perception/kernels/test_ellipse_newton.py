"""The compiled Newton building blocks give the numpy reference's bits, not just its values."""

from __future__ import annotations

import numpy as np
import pytest

from zcbf_gym.perception import ellipse_solvers as solvers
from zcbf_gym.perception.kernels import ellipse_newton as newton


def newton_matrix(rng: np.random.Generator, active: np.ndarray) -> np.ndarray:
    """A Newton matrix as the solver builds it: (K o K) + ridge on the active slots,
    identity rows elsewhere."""
    lifted = np.column_stack((rng.normal(size=(8, 2)), np.ones(8)))
    gram = lifted @ np.linalg.inv(lifted[active].T @ lifted[active] / active.sum()) @ lifted.T
    both = active[:, None] & active[None, :]
    return np.where(both, gram * gram + solvers.NEWTON_RIDGE * np.eye(8), np.eye(8))


@pytest.mark.parametrize("seed", range(20))
def test_elimination_matches_the_reference_bit_for_bit(seed: int) -> None:
    rng = np.random.default_rng(seed)
    active = np.zeros(8, dtype=bool)
    active[rng.choice(8, size=rng.integers(3, 7), replace=False)] = True
    matrix = newton_matrix(rng, active)
    reference = solvers.solve_symmetric_positive(matrix[None], active[None].astype(float))[0]
    # The kernel solves the active block only: the identity rows subtract exact zeros.
    block = matrix[np.ix_(active, active)].copy()
    solution = np.empty(8)
    assert newton.solve_ones(block, int(active.sum()), solution)
    np.testing.assert_array_equal(solution[: active.sum()], reference[active])
    np.testing.assert_array_equal(reference[~active], 0.0)
    np.testing.assert_allclose(reference, np.linalg.solve(matrix, active.astype(float)), rtol=1e-6)


def test_elimination_refuses_a_matrix_that_is_not_positive_definite() -> None:
    assert not newton.solve_ones(np.array([[1.0, 2.0], [2.0, 1.0]]), 2, np.empty(2))
    assert not newton.solve_ones(np.array([[np.nan]]), 1, np.empty(1))


@pytest.mark.parametrize("seed", range(10))
def test_moments_inverse_and_sums_match_the_reference_bit_for_bit(seed: int) -> None:
    rng = np.random.default_rng(seed)
    x, y = rng.normal(size=(1, 8)), rng.normal(size=(1, 8))
    features = solvers.quadratic_features(x, y)
    weights = rng.random((1, 8)) * (rng.random((1, 8)) > 0.3)
    weights /= weights.sum()
    raw = np.empty(6)
    newton.moments_of(weights[0], features[0], raw)
    np.testing.assert_array_equal(raw, solvers.raw_moments(weights, features)[0])
    inverse = np.empty(6)
    newton.inverse_moment(raw, inverse)
    np.testing.assert_array_equal(inverse, solvers.inverse_moment(raw[None])[0])
    values = rng.normal(size=8) * 10.0 ** rng.uniform(-5, 5, 8)
    assert newton.pairwise_sum8(values) == values.sum()
