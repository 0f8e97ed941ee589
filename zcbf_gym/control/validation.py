"""Argument checks shared by the control modules (ValueError naming the field and range)."""

from __future__ import annotations

import numpy as np

from zcbf_gym.common.reals import is_finite


def as_vector(value: object, size: int, name: str) -> np.ndarray:
    """``value`` as a finite float64 array of shape ``(size,)``, else an error naming it.

    TypeError for strings, booleans, complex numbers and objects: ``np.asarray(value,
    dtype=float)`` alone would parse ``["0.5", "0"]`` and drop an imaginary part with only
    a ComplexWarning, so a caller's bug would drive the robot (as in
    :func:`zcbf_gym.common.actions.validate_action`). ValueError for a shape other than
    ``(size,)`` or a NaN/inf entry.
    """
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as error:  # ragged nested lists
        raise ValueError(f"{name} must be a float array of shape ({size},)") from error
    if array.dtype.kind not in "iuf":
        raise TypeError(
            f"{name} must be a real (int or float) array of shape ({size},), got dtype "
            f"{array.dtype} {value!r}"
        )
    array = array.astype(np.float64)
    if array.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array}")
    return array


def require_int(owner: str, name: str, value: object, low: int, high: int | None = None) -> None:
    """ValueError ``"<owner>.<name> must be an int in [<low>, <high>]"`` unless it is one.

    ``bool`` is rejected although it is an ``int`` subclass: ``True`` as a count is a bug.
    ``high`` (None: no bound) refuses counts that would allocate or loop absurdly, or not
    fit the solvers' C integers, long before they are used.
    """
    too_big = high is not None and isinstance(value, int) and value > high
    if isinstance(value, bool) or not isinstance(value, int) or value < low or too_big:
        allowed = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ValueError(f"{owner}.{name} must be an int {allowed}, got {value!r}")


def check_time(name: str, value: object) -> None:
    """ValueError unless ``value`` is a finite real number (a time [s]; ``bool`` rejected)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a real number [s], got {value!r}")
    if not is_finite(value):
        raise ValueError(f"{name} must be finite, got {value}")
