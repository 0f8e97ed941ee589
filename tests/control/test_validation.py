"""as_vector: the control modules' vector check refuses what the env's action check refuses."""

from __future__ import annotations

import numpy as np
import pytest

from zcbf_gym.control.config import INT_RANGES, FilterConfig
from zcbf_gym.control.validation import as_vector, require_int


@pytest.mark.parametrize(
    "value",
    [[0.5 + 1j, 0.0], ["0.5", "0.1"], [True, False], np.array([0.1, 0.2], dtype=object), None],
)
def test_non_real_vectors_are_type_errors_naming_the_argument(value) -> None:
    # Found by tests/fuzz: these were cast to float (complex only with a ComplexWarning).
    with pytest.raises(TypeError, match="u_nom must be a real"):
        as_vector(value, 2, "u_nom")


@pytest.mark.parametrize(("value", "match"), [([1.0], "shape"), ([np.nan, 0], "finite")])
def test_bad_shapes_and_non_finite_entries_are_value_errors(value, match) -> None:
    with pytest.raises(ValueError, match=match):
        as_vector(value, 2, "u_nom")


def test_real_vectors_become_float64_copies() -> None:
    source = np.array([1, 2], dtype=np.int32)
    vector = as_vector(source, 2, "goal")
    assert vector.dtype == np.float64 and vector.tolist() == [1.0, 2.0]


def test_require_int_names_its_range() -> None:
    require_int("Owner", "count", 5, 1, 5)
    with pytest.raises(ValueError, match=r"Owner.count must be an int in \[1, 5\], got 6"):
        require_int("Owner", "count", 6, 1, 5)
    with pytest.raises(ValueError, match=r"Owner.count must be an int >= 1, got True"):
        require_int("Owner", "count", True, 1)


@pytest.mark.parametrize(
    ("field", "value"),
    [("max_active", 2**63), ("qp_max_iter", 2**63), ("mpc_max_obstacles", 65)],
)
def test_filter_config_refuses_absurd_counts(field, value) -> None:
    # Found by tests/fuzz: these crashed when the filter was built (numpy, OSQP).
    high = INT_RANGES[field][1]
    with pytest.raises(ValueError, match=rf"FilterConfig.{field} must be an int in \[1, {high}\]"):
        FilterConfig(**{field: value})
