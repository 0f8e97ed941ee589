"""Argument checks shared by the control modules (ValueError naming the field and range)."""

from __future__ import annotations

import numpy as np


def as_vector(value: object, size: int, name: str) -> np.ndarray:
    """``value`` as a finite float64 array of shape ``(size,)``, else ValueError naming it."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be a float array of shape ({size},)") from error
    if array.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array}")
    return array


def require_int(owner: str, name: str, value: object, low: int) -> None:
    """ValueError ``"<owner>.<name> must be an int >= <low>"`` unless ``value`` is such an int.

    ``bool`` is rejected although it is an ``int`` subclass: ``True`` as a count is a bug.
    """
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{owner}.{name} must be an int >= {low}, got {value!r}")


def check_time(name: str, value: object) -> None:
    """ValueError unless ``value`` is a finite real number (a time [s]; ``bool`` rejected)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a real number [s], got {value!r}")
    if not np.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
