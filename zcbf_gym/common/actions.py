"""The one check of a normalized action at the API boundary (env and safety wrapper).

Both :meth:`NavigationEnv.step <zcbf_gym.envs.navigation.NavigationEnv.step>` and
:meth:`SafetyFilterWrapper.step <zcbf_gym.wrappers.safety_filter.SafetyFilterWrapper.step>`
call :func:`validate_action`, so the bare env and the filtered one accept and refuse the
same things. ``np.asarray(action, dtype=float)`` alone would quietly execute strings
(``["0.5", "0.1"]``), booleans, object arrays and complex numbers (dropping the imaginary
part with only a ``ComplexWarning``): a policy bug would then drive the robot.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from zcbf_gym.common.reals import as_float

ACTION_SHAPE = (2,)
_REAL_KINDS = "iuf"  # signed and unsigned ints, floats; not bool, complex, str, object


def validate_action(action: Any, owner: str = "action") -> np.ndarray:
    """``action`` as a new float64 array of shape ``(2,)``, or a named error.

    Accepted: a numpy array, list or tuple of two real numbers (ints or floats of any
    width). Values outside ``[-1, 1]`` are allowed here (the robot clips them).

    Raises:
        TypeError: for strings, booleans, complex numbers, ``None`` or other objects.
        ValueError: for a shape other than ``(2,)`` or a NaN/inf entry: a non-finite
            command has no safe meaning, so it is refused rather than clipped.
    """
    if isinstance(action, (list, tuple)):
        for value in action:
            # np.bool_ is not a numbers.Real; Python's bool is, and must not pass.
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise TypeError(
                    f"{owner} must hold real numbers (int or float), got "
                    f"{type(value).__name__} {value!r} in {action!r}"
                )
        if len(action) != 2:
            raise ValueError(f"{owner} must have shape {ACTION_SHAPE}, got ({len(action)},)")
        first, second = as_float(action[0]), as_float(action[1])
    else:
        array = np.asarray(action)
        if array.dtype.kind not in _REAL_KINDS:
            raise TypeError(
                f"{owner} must be a real numeric array of shape {ACTION_SHAPE} (int or float "
                f"dtype), got {type(action).__name__} of dtype {array.dtype} {action!r}"
            )
        if array.shape != ACTION_SHAPE:
            raise ValueError(f"{owner} must have shape {ACTION_SHAPE}, got {array.shape}")
        first, second = array.tolist()
    # math on two Python floats: several times cheaper than numpy ufuncs on a 2-vector,
    # and this runs on every step.
    if not (math.isfinite(first) and math.isfinite(second)):
        raise ValueError(f"{owner} must be finite (no NaN/inf), got {[first, second]}")
    return np.array((first, second), dtype=np.float64)  # new: the caller's is never aliased
