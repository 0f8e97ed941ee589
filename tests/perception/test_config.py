"""PerceptionConfig: int fields are bounded where they are given, not in the control loop."""

from __future__ import annotations

import numpy as np
import pytest

from zcbf_gym.perception.config import MAX_COUNT, MAX_SCANS, PerceptionConfig


@pytest.mark.parametrize(
    ("field", "value", "bound"),
    [
        ("max_exact_ellipses", 2**63, MAX_COUNT),  # found by tests/fuzz: OverflowError in a kernel
        ("ellipse_max_iterations", 10**400, MAX_COUNT),
        ("motion_window", MAX_SCANS + 1, MAX_SCANS),  # found by tests/fuzz: MemoryError/ValueError
        ("motion_span", 2**63, MAX_SCANS),
    ],
)
def test_absurd_counts_are_refused_naming_the_bound(field, value, bound) -> None:
    with pytest.raises(
        ValueError, match=rf"PerceptionConfig.{field} must be an int in \[\d, {bound}\]"
    ):
        PerceptionConfig(**{field: value})


@pytest.mark.parametrize("field", ["neighbour_distance", "scan_period", "max_segment_length"])
def test_ints_beyond_the_float_range_are_not_finite(field) -> None:
    with pytest.raises(ValueError, match=f"PerceptionConfig.{field} must be finite"):
        PerceptionConfig(**{field: 10**400})


def test_the_bounds_themselves_are_accepted() -> None:
    config = PerceptionConfig(motion_window=MAX_SCANS, motion_span=MAX_SCANS, max_tracks=MAX_COUNT)
    assert config.motion_window == MAX_SCANS


@pytest.mark.parametrize(
    ("field", "value", "error"),
    [("min_points", 3.0, TypeError), ("min_points", True, TypeError), ("min_points", 0, ValueError),
     ("ellipse_warm_start", 1, TypeError), ("neighbour_distance", "0.1", TypeError),
     ("neighbour_distance", 0.0, ValueError), ("slow_scan_factor", 1.0, ValueError),
     ("max_segment_length", -1.0, ValueError), ("max_segment_length", "1", TypeError),
     ("backend", "cuda", ValueError), ("backend", None, TypeError),
     ("motion_min_scans", 11, ValueError)],
)  # fmt: skip
def test_errors_follow_the_rule_and_name_the_field(field, value, error) -> None:
    with pytest.raises(error, match=rf"PerceptionConfig\.{field}"):
        PerceptionConfig(**{field: value})


def test_valid_values_are_stored_normalised() -> None:
    config = PerceptionConfig(neighbour_distance=1, max_segment_length=2, min_points=np.int64(4))
    assert type(config.neighbour_distance) is float and type(config.max_segment_length) is float
    assert type(config.min_points) is int and config.min_points == 4
    assert PerceptionConfig(max_segment_length=None).max_segment_length is None
    assert PerceptionConfig.for_scan_period(0.25).scan_period == 0.25
    with pytest.raises(TypeError, match="scan_period"):
        PerceptionConfig.for_scan_period("0.1")
