"""PerceptionConfig: int fields are bounded where they are given, not in the control loop."""

from __future__ import annotations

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
    with pytest.raises(ValueError, match=f"PerceptionConfig.{field} must be <= {bound}"):
        PerceptionConfig(**{field: value})


@pytest.mark.parametrize("field", ["neighbour_distance", "scan_period", "max_segment_length"])
def test_ints_beyond_the_float_range_are_not_finite(field) -> None:
    with pytest.raises(ValueError, match=f"PerceptionConfig.{field} must be finite"):
        PerceptionConfig(**{field: 10**400})


def test_the_bounds_themselves_are_accepted() -> None:
    config = PerceptionConfig(motion_window=MAX_SCANS, motion_span=MAX_SCANS, max_tracks=MAX_COUNT)
    assert config.motion_window == MAX_SCANS
