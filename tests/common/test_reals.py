"""Finiteness helpers: ints beyond the float range are infinite, not an OverflowError."""

from __future__ import annotations

import math
from fractions import Fraction

import pytest

from zcbf_gym.common.reals import as_float, is_finite


@pytest.mark.parametrize(
    ("value", "expected"),
    [(10**400, math.inf), (-(10**400), -math.inf), (3, 3.0), (Fraction(1, 4), 0.25)],
)
def test_as_float_maps_huge_ints_to_signed_infinity(value, expected) -> None:
    assert as_float(value) == expected


@pytest.mark.parametrize(
    ("value", "expected"),
    [(10**400, False), (-(10**400), False), (math.nan, False), (math.inf, False), (1e308, True)],
)
def test_is_finite_answers_instead_of_overflowing(value, expected) -> None:
    assert is_finite(value) is expected
