"""The one validation rule: TypeError for the wrong kind, ValueError for a wrong value."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from zcbf_gym.common.validation import (
    NON_NEGATIVE,
    POSITIVE,
    as_vector,
    check_bool,
    check_choice,
    check_fields,
    check_instance,
    check_int,
    check_ints,
    check_known_keys,
    check_optional_real,
    check_real,
    check_reals,
    check_sequence,
    check_str,
    check_typed_fields,
    is_real,
)


@pytest.mark.parametrize("value", ["1.0", None, True, np.True_, 1 + 2j, [1.0], object()])
def test_real_of_the_wrong_kind_is_a_type_error(value: object) -> None:
    with pytest.raises(TypeError, match=r"Cfg\.gain must be a real number > 0"):
        check_real("Cfg", "gain", value, low=0.0, low_inclusive=False)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 10**400, 0.0, -1.0])
def test_real_out_of_range_or_not_finite_is_a_value_error(value: object) -> None:
    with pytest.raises(ValueError, match=r"Cfg\.gain must be"):
        check_real("Cfg", "gain", value, low=0.0, low_inclusive=False)


def test_real_returns_a_float_and_names_both_bounds() -> None:
    assert check_real("Cfg", "x", np.int64(3), low=0, high=3) == 3.0
    assert type(check_real("Cfg", "x", np.float32(0.5))) is float
    with pytest.raises(ValueError, match=r"in \[0, 3\), got 3"):
        check_real("Cfg", "x", 3, low=0, high=3, high_inclusive=False)
    with pytest.raises(ValueError, match=r"^x must be a real number <= 1, got 2$"):
        check_real("", "x", 2, high=1)
    with pytest.raises(ValueError, match=r"^x must be a real number in \(0, 2 pi\], got 7$"):
        check_real("", "x", 7, low=0.0, high=6.3, range_text="in (0, 2 pi]")
    with pytest.raises(TypeError, match=r"^x must be a real number in \(0, 2 pi\], got '1'$"):
        check_real("", "x", "1", low=0.0, high=6.3, range_text="in (0, 2 pi]")


@pytest.mark.parametrize("value", [3.0, True, "3", None, np.float64(3)])
def test_int_of_the_wrong_kind_is_a_type_error(value: object) -> None:
    with pytest.raises(TypeError, match=r"Cfg\.count must be an int in \[1, 10\]"):
        check_int("Cfg", "count", value, low=1, high=10)


def test_int_out_of_range_is_a_value_error_and_numpy_ints_are_ints() -> None:
    with pytest.raises(ValueError, match=r"got 11"):
        check_int("Cfg", "count", 11, low=1, high=10)
    with pytest.raises(ValueError, match=r"must be an int >= 1, got 0"):
        check_int("Cfg", "count", 0, low=1)
    assert type(check_int("Cfg", "count", np.int32(4), low=1)) is int


def test_bool_choice_and_instance() -> None:
    assert check_bool("Cfg", "flag", np.True_) is True
    with pytest.raises(TypeError, match=r"Cfg\.flag must be a bool, got 1"):
        check_bool("Cfg", "flag", 1)
    assert check_choice("Cfg", "mode", "a", ("a", "b")) == "a"
    with pytest.raises(ValueError, match=r"one of 'a', 'b', got 'c'"):
        check_choice("Cfg", "mode", "c", ("a", "b"))
    with pytest.raises(TypeError, match=r"one of 'a', 'b', got 1"):
        check_choice("Cfg", "mode", 1, ("a", "b"))
    assert check_instance("Cfg", "inner", None, int, allow_none=True) is None
    with pytest.raises(TypeError, match=r"Cfg\.inner must be a int or None, got str"):
        check_instance("Cfg", "inner", "x", int, allow_none=True)


def test_reals_checks_length_kind_and_each_entry() -> None:
    assert check_reals("Cfg", "w", [1, 2.5], 2, low=0.0) == (1.0, 2.5)
    assert check_reals("Cfg", "w", np.array([1.0, 2.0]), 2) == (1.0, 2.0)
    with pytest.raises(TypeError, match=r"Cfg\.w must be a sequence of 2 real numbers"):
        check_reals("Cfg", "w", "ab", 2)
    with pytest.raises(TypeError, match=r"Cfg\.w must be a sequence"):
        check_reals("Cfg", "w", 1.0, 2)
    with pytest.raises(ValueError, match=r"Cfg\.w must hold 2 real numbers"):
        check_reals("Cfg", "w", (1.0, 2.0, 3.0), 2)
    with pytest.raises(ValueError, match=r"Cfg\.w must hold 2 real numbers"):
        check_reals("Cfg", "w", np.ones((2, 1)), 2)
    with pytest.raises(TypeError, match=r"Cfg\.w\[1\] must be a real number"):
        check_reals("Cfg", "w", (1.0, "2"), 2)
    with pytest.raises(ValueError, match=r"Cfg\.w\[0\] must be a real number >= 0"):
        check_reals("Cfg", "w", (-1.0, 2.0), 2, low=0.0)


def test_is_real() -> None:
    assert is_real(1) and is_real(np.float32(1)) and is_real(10**400)
    assert not any(is_real(v) for v in (True, np.bool_(False), "1", 1j, None))


def test_optional_real_takes_none_and_otherwise_checks_a_real() -> None:
    assert check_optional_real("Cfg", "cap", None, low=0.0) is None
    assert check_optional_real("Cfg", "cap", 2, low=0.0) == 2.0
    with pytest.raises(TypeError, match=r"Cfg\.cap must be a real number >= 0.0 or None, got '2'"):
        check_optional_real("Cfg", "cap", "2", low=0.0)
    with pytest.raises(ValueError, match=r"Cfg\.cap must be a real number >= 0.0, got -1"):
        check_optional_real("Cfg", "cap", -1, low=0.0)


def test_str_refuses_other_kinds_and_an_empty_name_when_asked() -> None:
    assert check_str("Cfg", "name", "") == ""
    assert check_str("Cfg", "name", "cpu", empty=False) == "cpu"
    with pytest.raises(TypeError, match=r"Cfg\.name must be a str, got 3"):
        check_str("Cfg", "name", 3)
    with pytest.raises(ValueError, match=r"Cfg\.name must be a non-empty str, got ''"):
        check_str("Cfg", "name", "", empty=False)


def test_known_keys_lists_the_unknown_and_the_known() -> None:
    check_known_keys("Env", "lidar", {"a"}, ("a", "b"))
    expected = r"^Env\.lidar: unknown fields \['c'\]; known: \['a', 'b'\]$"
    with pytest.raises(ValueError, match=expected):
        check_known_keys("Env", "lidar", ["c", "a"], ("b", "a"), what="fields")


@pytest.mark.parametrize(
    "value",
    [[0.5 + 1j, 0.0], ["0.5", "0.1"], [True, False], np.array([0.1, 0.2], dtype=object), None],
)
def test_non_real_vectors_are_type_errors_naming_the_argument(value) -> None:
    # Found by tests/fuzz: these were cast to float (complex only with a ComplexWarning).
    with pytest.raises(TypeError, match="u_nom must be a real"):
        as_vector(value, 2, "u_nom")


@pytest.mark.parametrize(
    ("value", "match"), [([1.0], "shape"), ([np.nan, 0], "finite"), ([[1.0], [1.0, 2.0]], "shape")]
)
def test_bad_shapes_and_non_finite_entries_are_value_errors(value, match) -> None:
    with pytest.raises(ValueError, match=match):
        as_vector(value, 2, "u_nom")


def test_real_vectors_become_float64_copies() -> None:
    source = np.array([1, 2], dtype=np.int32)
    vector = as_vector(source, 2, "goal")
    assert vector.dtype == np.float64 and vector.tolist() == [1.0, 2.0]


def test_sequence_takes_lists_tuples_and_arrays_and_counts_the_entries() -> None:
    assert check_sequence("Cfg", "rows", [1, 2], min_len=2) == (1, 2)
    assert len(check_sequence("Cfg", "rows", np.zeros((3, 2)))) == 3
    for value in ("ab", 3, None, np.float64(1.0), np.array(1.0), {1, 2}):
        with pytest.raises(TypeError, match=r"Cfg\.rows must be a sequence"):
            check_sequence("Cfg", "rows", value)
    with pytest.raises(ValueError, match=r"Cfg\.rows needs at least 1 entries, got 0"):
        check_sequence("Cfg", "rows", (), min_len=1)


@dataclass(frozen=True)
class _Settings:
    gain: float = 1.0
    margin: float = 0.0
    count: int = 3


def test_fields_are_checked_in_order_and_stored_normalised() -> None:
    settings = _Settings(gain=np.float32(2.0), margin=0, count=np.int64(4))
    check_fields(settings, check_real, {"gain": POSITIVE, "margin": NON_NEGATIVE})
    check_fields(settings, check_int, {"count": {"low": 1}})
    assert (settings.gain, settings.margin, settings.count) == (2.0, 0.0, 4)
    assert [type(v) for v in (settings.gain, settings.margin, settings.count)] == [
        float,
        float,
        int,
    ]
    with pytest.raises(ValueError, match=r"^_Settings\.gain must be a real number > 0.0, got 0$"):
        check_fields(_Settings(gain=0, margin=-1), check_real, {"gain": POSITIVE, "margin": {}})
    with pytest.raises(TypeError, match=r"^_Settings\.count must be an int >= 1, got 2.0$"):
        check_fields(_Settings(count=2.0), check_int, {"count": {"low": 1}})


def test_ints_checks_length_kind_and_each_entry() -> None:
    assert check_ints("Cfg", "rgb", np.array([1, 2, 255], dtype=np.uint8), 3, high=255) == (
        1,
        2,
        255,
    )
    with pytest.raises(TypeError, match=r"Cfg\.rgb must be a sequence of 3 ints"):
        check_ints("Cfg", "rgb", "red", 3)
    with pytest.raises(ValueError, match=r"Cfg\.rgb must hold 3 ints"):
        check_ints("Cfg", "rgb", (1, 2), 3)
    with pytest.raises(TypeError, match=r"Cfg\.rgb\[1\] must be an int in \[0, 255\], got 2.0"):
        check_ints("Cfg", "rgb", (1, 2.0, 3), 3, low=0, high=255)
    with pytest.raises(ValueError, match=r"Cfg\.rgb\[2\] must be an int in \[0, 255\], got 256"):
        check_ints("Cfg", "rgb", (1, 2, 256), 3, low=0, high=255)


@dataclass(frozen=True)
class _Typed:
    flag: bool = True
    count: int = 3
    gain: float = 1.0
    name: str = "x"
    pair: tuple[float, float] = (1.0, 2.0)


def test_typed_fields_check_each_bool_int_and_float_and_leave_the_others() -> None:
    typed = _Typed(flag=np.True_, count=np.int64(2), gain=2, name=3, pair="ab")  # type: ignore[arg-type]
    check_typed_fields(typed, {"count": {"low": 1}, "gain": POSITIVE})
    assert (typed.flag, typed.count, typed.gain) == (True, 2, 2.0)
    assert [type(v) for v in (typed.flag, typed.count, typed.gain)] == [bool, int, float]
    assert (typed.name, typed.pair) == (3, "ab")  # not annotated bool, int or float
    with pytest.raises(TypeError, match=r"^_Typed\.flag must be a bool, got 1$"):
        check_typed_fields(_Typed(flag=1), {})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^_Typed\.gain must be finite \(a real number\)"):
        check_typed_fields(_Typed(gain=math.inf), {})
    with pytest.raises(ValueError, match=r"^_Typed\.count must be an int >= 1, got 0$"):
        check_typed_fields(_Typed(count=0), {"count": {"low": 1}})
