"""Argument checks for every config and API boundary of the package, with one rule.

The rule, as in Python and numpy themselves:

- ``TypeError`` when the value is not of the required *kind*: a string, ``None``, a
  complex number or an object where a real number is needed, a float where a count is
  needed, a ``bool`` where a number is needed (``True`` as a gain or a count is a caller's
  bug although ``bool`` subclasses ``int``), a non-string where a name is needed, a
  container of the wrong type.
- ``ValueError`` when the kind is right but the value is not allowed: out of range, NaN or
  inf, a name that is not among the choices, a sequence or array of the wrong length or
  shape.

Every message names the field as ``"<owner>.<name>"`` (just ``<name>`` for a function
argument, ``owner=""``), says what is allowed and shows what was given, e.g.
``"FilterConfig.gamma must be a real number > 0, got -1.0"``.

The checks return the normalised value (``float`` for reals, ``int`` for counts, a tuple
of floats for fixed-length sequences), so a frozen dataclass stores what it checked::

    object.__setattr__(self, "gamma", check_real("FilterConfig", "gamma", self.gamma, **POSITIVE))

or, for a table of fields with one check each, :func:`check_fields`::

    check_fields(self, check_real, {"gamma": POSITIVE, "buffer_margin": NON_NEGATIVE})

or, for every field annotated ``bool``, ``int`` or ``float`` at once (each with its
bounds, a field without any still checked for its kind and finiteness),
:func:`check_typed_fields`::

    check_typed_fields(self, {"gamma": POSITIVE, "max_active": {"low": 1, "high": 1024}})
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence
from types import MappingProxyType
from typing import Any

import numpy as np

from zcbf_gym.common.reals import as_float, is_finite

__all__ = [
    "NON_NEGATIVE",
    "POSITIVE",
    "as_vector",
    "check_bool",
    "check_choice",
    "check_fields",
    "check_instance",
    "check_int",
    "check_ints",
    "check_known_keys",
    "check_optional_real",
    "check_points",
    "check_real",
    "check_reals",
    "check_sequence",
    "check_str",
    "check_typed_fields",
    "field_name",
    "is_real",
]

POSITIVE: Mapping[str, Any] = MappingProxyType({"low": 0.0, "low_inclusive": False})
"""The bounds (keywords of :func:`check_real`) of a real number that must be > 0."""
NON_NEGATIVE: Mapping[str, Any] = MappingProxyType({"low": 0.0})
"""The bounds of a real number that must be >= 0."""


def field_name(owner: str, name: str) -> str:
    """``"owner.name"``, or ``name`` alone when ``owner`` is empty (a function argument)."""
    return f"{owner}.{name}" if owner else name


def is_real(value: object) -> bool:
    """Whether ``value`` is a real number (int, float, numpy integer/floating), not a bool."""
    kind = type(value)
    if kind is float or kind is int:  # the common case, without the ABC check (~10x faster)
        return True
    if isinstance(value, (bool, np.bool_)):
        return False
    return isinstance(value, numbers.Real)


def _range_text(
    low: float | None, high: float | None, low_inclusive: bool, high_inclusive: bool
) -> str:
    low_op = ">=" if low_inclusive else ">"
    high_op = "<=" if high_inclusive else "<"
    if low is not None and high is not None:
        left = "[" if low_inclusive else "("
        right = "]" if high_inclusive else ")"
        return f" in {left}{low}, {high}{right}"
    if low is not None:
        return f" {low_op} {low}"
    if high is not None:
        return f" {high_op} {high}"
    return ""


def _in_range(
    value: float,
    low: float | None,
    high: float | None,
    low_inclusive: bool,
    high_inclusive: bool,
) -> bool:
    if low is not None and not (value >= low if low_inclusive else value > low):
        return False
    return high is None or (value <= high if high_inclusive else value < high)


def _real_text(bounds: Mapping[str, Any]) -> str:
    """``"a real number in [0, 1]"``: what :func:`check_real` with the keywords ``bounds``
    allows, for its messages."""
    text = bounds.get("range_text")
    if text is None:
        low_inclusive = bounds.get("low_inclusive", True)
        high_inclusive = bounds.get("high_inclusive", True)
        text = _range_text(bounds.get("low"), bounds.get("high"), low_inclusive, high_inclusive)
    return f"a real number {text.strip()}".rstrip()


def check_real(
    owner: str,
    name: str,
    value: object,
    *,
    low: float | None = None,
    high: float | None = None,
    low_inclusive: bool = True,
    high_inclusive: bool = True,
    range_text: str | None = None,
) -> float:
    """``value`` as a finite ``float`` within the bounds (None: unbounded on that side).

    ``range_text`` replaces the generated description of the bounds in the messages where
    a bound is derived and its origin says more than its digits, e.g. ``"in (0, 2 pi]
    [rad]"`` or ``"in [0, 0.1 range_max] = [0, 0.35] [m]"``. The messages are built only
    on failure: the check runs per scan in :class:`~zcbf_gym.common.laser_scan.LaserScan`.

    Raises:
        TypeError: not a real number (``bool`` included).
        ValueError: NaN, inf (an int beyond the float range counts as inf) or out of range.
    """
    if is_real(value):
        number = as_float(value)
        if math.isfinite(number) and _in_range(number, low, high, low_inclusive, high_inclusive):
            return number
    where = field_name(owner, name)
    given = {"low": low, "high": high, "range_text": range_text}
    allowed = _real_text(
        {**given, "low_inclusive": low_inclusive, "high_inclusive": high_inclusive}
    )
    if not is_real(value):
        raise TypeError(f"{where} must be {allowed}, got {value!r}")
    if not is_finite(value):
        raise ValueError(f"{where} must be finite ({allowed}), got {value!r}")
    raise ValueError(f"{where} must be {allowed}, got {value!r}")


def check_optional_real(owner: str, name: str, value: object, **bounds: Any) -> float | None:
    """None if ``value`` is None, else ``check_real(owner, name, value, **bounds)`` (its
    TypeError's message allows None too)."""
    if value is None:
        return None
    if not is_real(value):
        allowed = _real_text(bounds)
        raise TypeError(f"{field_name(owner, name)} must be {allowed} or None, got {value!r}")
    return check_real(owner, name, value, **bounds)


def check_int(
    owner: str, name: str, value: object, *, low: int | None = None, high: int | None = None
) -> int:
    """``value`` as an ``int`` in ``[low, high]`` (None: unbounded on that side).

    Upper bounds refuse counts that would allocate or loop absurdly, or not fit a solver's
    C integers, long before they are used.

    Raises:
        TypeError: not an integer (a float such as ``3.0`` included, and ``bool``).
        ValueError: out of range.
    """
    if not isinstance(value, (bool, np.bool_)) and isinstance(value, numbers.Integral):
        number = int(value)
        if _in_range(number, low, high, True, True):
            return number
    where = field_name(owner, name)
    allowed = "an int" + _range_text(low, high, True, True)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{where} must be {allowed}, got {value!r}")
    raise ValueError(f"{where} must be {allowed}, got {value!r}")


def check_bool(owner: str, name: str, value: object) -> bool:
    """``value`` if it is a ``bool`` (numpy's too); TypeError otherwise (``1`` included)."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{field_name(owner, name)} must be a bool, got {value!r}")
    return bool(value)


def check_str(owner: str, name: str, value: object, *, empty: bool = True) -> str:
    """``value`` if it is a ``str``: TypeError otherwise, ValueError if empty and not ``empty``."""
    where = field_name(owner, name)
    allowed = "a str" if empty else "a non-empty str"
    if not isinstance(value, str):
        raise TypeError(f"{where} must be {allowed}, got {value!r}")
    if not (empty or value):
        raise ValueError(f"{where} must be {allowed}, got {value!r}")
    return value


def check_choice(owner: str, name: str, value: object, choices: Collection[str]) -> str:
    """``value`` if it is one of the string ``choices``.

    Raises:
        TypeError: not a string.
        ValueError: a string that is not among the choices (the message lists them).
    """
    if isinstance(value, str) and value in choices:
        return value
    where = field_name(owner, name)
    listed = ", ".join(repr(choice) for choice in choices)
    if not isinstance(value, str):
        raise TypeError(f"{where} must be one of {listed}, got {value!r}")
    raise ValueError(f"{where} must be one of {listed}, got {value!r}")


def check_reals(
    owner: str, name: str, value: object, size: int, **bounds: Any
) -> tuple[float, ...]:
    """``value`` (a sequence or 1-D array of ``size`` reals) as a tuple of floats, each
    within ``bounds`` (the keywords of :func:`check_real`).

    Raises:
        TypeError: not a sequence or array (a string included), or an entry not real.
        ValueError: a length other than ``size``, or an entry non-finite or out of range.
    """
    entries = _entries(owner, name, value, size, "real numbers")
    return tuple(
        check_real(owner, f"{name}[{index}]", entry, **bounds)
        for index, entry in enumerate(entries)
    )


def check_ints(owner: str, name: str, value: object, size: int, **bounds: Any) -> tuple[int, ...]:
    """``value`` (a sequence or 1-D array of ``size`` ints) as a tuple of ints, each within
    ``bounds`` (``low``, ``high`` of :func:`check_int`), e.g. an RGB colour.

    Raises:
        TypeError: not a sequence or array (a string included), or an entry not an int.
        ValueError: a length other than ``size``, or an entry out of range.
    """
    entries = _entries(owner, name, value, size, "ints")
    return tuple(
        check_int(owner, f"{name}[{index}]", entry, **bounds) for index, entry in enumerate(entries)
    )


def _entries(owner: str, name: str, value: object, size: int, kind: str) -> list:
    where = field_name(owner, name)
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise TypeError(f"{where} must be a sequence of {size} {kind}, got {value!r}")
    entries = list(np.ravel(value)) if isinstance(value, np.ndarray) else list(value)
    if len(entries) != size or (isinstance(value, np.ndarray) and value.ndim != 1):
        raise ValueError(f"{where} must hold {size} {kind}, got {value!r}")
    return entries


def check_sequence(owner: str, name: str, value: object, *, min_len: int = 0) -> tuple:
    """``value`` (a sequence or an array, not a string) as a tuple of its entries.

    Raises:
        TypeError: not a sequence or array (a string included).
        ValueError: fewer than ``min_len`` entries.
    """
    where = field_name(owner, name)
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise TypeError(f"{where} must be a sequence, got {value!r}")
    if isinstance(value, np.ndarray) and value.ndim == 0:
        raise TypeError(f"{where} must be a sequence, got a 0-d array {value!r}")
    if len(value) < min_len:
        raise ValueError(f"{where} needs at least {min_len} entries, got {len(value)}")
    return tuple(value)


def check_points(owner: str, name: str, value: object, min_count: int) -> tuple:
    """``value``, a sequence of at least ``min_count`` points ``(x, y)`` [m], as a tuple of
    float pairs (polygon vertices, waypoints, goals).

    Raises:
        TypeError: not a sequence or array (a string included), or a coordinate not real.
        ValueError: fewer than ``min_count`` points, a point without two coordinates, or a
            non-finite coordinate.
    """
    where = field_name(owner, name)
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise TypeError(f"{where} must be a sequence of (x, y) points, got {value!r}")
    if len(value) < min_count:
        raise ValueError(f"{where} needs at least {min_count} points, got {len(value)}")
    return tuple(check_reals(owner, f"{name}[{i}]", p, 2) for i, p in enumerate(value))


def check_instance(
    owner: str,
    name: str,
    value: object,
    kind: type | tuple[type, ...],
    *,
    allow_none: bool = False,
) -> object:
    """``value`` if it is an instance of ``kind`` (or None when ``allow_none``); TypeError."""
    if value is None and allow_none:
        return value
    if not isinstance(value, kind):
        kinds = kind if isinstance(kind, tuple) else (kind,)
        names = " or ".join(k.__name__ for k in kinds) + (" or None" if allow_none else "")
        raise TypeError(
            f"{field_name(owner, name)} must be a {names}, got {type(value).__name__} {value!r}"
        )
    return value


def check_known_keys(
    owner: str, name: str, given: Iterable[str], known: Collection[str], what: str = "keys"
) -> None:
    """ValueError ``"<owner>.<name>: unknown <what> [...]; known: [...]"`` for keys (of a
    mapping of settings) that are not among ``known``; nothing when all are."""
    unknown = sorted(set(given) - set(known))
    if unknown:
        raise ValueError(
            f"{field_name(owner, name)}: unknown {what} {unknown}; known: {sorted(known)}"
        )


def as_vector(value: object, size: int, name: str) -> np.ndarray:
    """``value`` as a finite float64 array of shape ``(size,)``: a run-time array argument.

    TypeError for strings, booleans, complex numbers and objects: ``np.asarray(value,
    dtype=float)`` alone would parse ``["0.5", "0"]`` and drop an imaginary part with only
    a ComplexWarning, so a caller's bug would drive the robot (as in
    :func:`zcbf_gym.common.actions.validate_action`). ValueError for a shape other than
    ``(size,)`` (ragged nested lists included) or a NaN/inf entry.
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
    if not np.isfinite(array).all():  # the method: np.all's dispatch costs more than the test
        raise ValueError(f"{name} must be finite, got {array}")
    return array


def check_fields(
    config: object, check: Callable[..., object], rules: Mapping[str, Mapping[str, Any]]
) -> None:
    """Check the fields of a (frozen) dataclass named in ``rules`` and store the results.

    For each ``name: keywords``, ``check(type(config).__name__, name, config.<name>,
    **keywords)`` (e.g. :func:`check_real` with :data:`POSITIVE`, :func:`check_int` with
    ``{"low": 1}``) replaces the field with its normalised value; the first bad field raises.
    """
    owner = type(config).__name__
    for name, keywords in rules.items():
        object.__setattr__(config, name, check(owner, name, getattr(config, name), **keywords))


def check_typed_fields(config: object, bounds: Mapping[str, Mapping[str, Any]]) -> None:
    """Check and store every field of the dataclass ``config`` annotated ``bool``, ``int``
    or ``float``, in their order: :func:`check_bool`, :func:`check_int` or
    :func:`check_real` with the keywords ``bounds.get(name, {})``.

    So a field added later is checked for its kind (and a float for finiteness) although
    nobody listed it. Fields of other annotations (tuples, optional values, strings,
    nested configs) are the caller's.
    """
    owner = type(config).__name__
    for item in dataclasses.fields(config):  # type: ignore[arg-type]
        kind = item.type if isinstance(item.type, str) else getattr(item.type, "__name__", "")
        check = _CHECK_OF_TYPE.get(kind)
        if check is not None:
            value = check(owner, item.name, getattr(config, item.name), **bounds.get(item.name, {}))
            object.__setattr__(config, item.name, value)


_CHECK_OF_TYPE: dict[str, Callable[..., object]] = {
    "bool": check_bool,
    "int": check_int,
    "float": check_real,
}
