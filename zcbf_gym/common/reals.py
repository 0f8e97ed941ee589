"""Finiteness checks for argument validation that also take Python ints of any size.

``math.isfinite(10**400)`` and ``float(10**400)`` raise OverflowError: an int too large
for a float is a real number, so the validators must refuse it with their own named
ValueError ("must be finite"), not crash with an error type no caller expects.
"""

from __future__ import annotations

import math


def as_float(value: object) -> float:
    """``float(value)``, or ``+-inf`` for a real number beyond the float range."""
    try:
        return float(value)  # type: ignore[arg-type]
    except OverflowError:
        return math.inf if value > 0 else -math.inf  # type: ignore[operator]


def is_finite(value: object) -> bool:
    """``math.isfinite(value)``, False (not OverflowError) for a number beyond floats."""
    try:
        return math.isfinite(value)  # type: ignore[arg-type]
    except OverflowError:
        return False
