"""FilterConfig's checks: one call per field, TypeError for the kind, ValueError for the value."""

from __future__ import annotations

import pytest

from zcbf_gym.control.config import INT_RANGES, FilterConfig


@pytest.mark.parametrize(
    ("field", "value"),
    [("max_active", 2**63), ("qp_max_iter", 2**63), ("mpc_max_obstacles", 65)],
)
def test_filter_config_refuses_absurd_counts(field, value) -> None:
    # Found by tests/fuzz: these crashed when the filter was built (numpy, OSQP).
    high = INT_RANGES[field][1]
    with pytest.raises(ValueError, match=rf"FilterConfig.{field} must be an int in \[1, {high}\]"):
        FilterConfig(**{field: value})


@pytest.mark.parametrize(
    ("field", "value"),
    [("max_active", True), ("max_active", 3.0), ("gamma", True), ("gamma", "2"),
     ("qp_polish", 1), ("input_weights", 1.0), ("max_pose_jump", (0.1, "0.2")),
     ("blend_profile", 3), ("mpc", "default"), ("perception", {})],
)  # fmt: skip
def test_the_wrong_kind_is_a_type_error_naming_the_field(field, value) -> None:
    with pytest.raises(TypeError, match=rf"FilterConfig\.{field}"):
        FilterConfig(**{field: value})


@pytest.mark.parametrize(
    ("field", "value", "allowed"),
    [("gamma", 0.0, "> 0"), ("buffer_margin", -0.1, ">= 0"), ("gamma", float("nan"), "finite"),
     ("input_weights", (1.0, 0.0), r"\[1\] must be a real number > 0"),
     ("input_weights", (1.0,), "must hold 2"), ("max_pose_jump", (0.1, -1.0), "> 0"),
     ("blend_profile", "cubic", "'smoothstep'"), ("backend", "cuda", "'numba'"),
     ("backup_retry_max", 0.1, "backup_retry_time")],
)  # fmt: skip
def test_a_wrong_value_is_a_value_error_naming_field_and_range(field, value, allowed) -> None:
    with pytest.raises(ValueError, match=rf"FilterConfig\.{field}.*{allowed}"):
        FilterConfig(**{field: value})


def test_valid_values_are_stored_normalised() -> None:
    config = FilterConfig(gamma=3, input_weights=[1, 2], max_pose_jump=[1, 1], max_active=4)
    assert type(config.gamma) is float and config.gamma == 3.0
    assert config.input_weights == (1.0, 2.0) and type(config.input_weights[0]) is float
    assert config.max_pose_jump == (1.0, 1.0) and config.max_active == 4
    assert FilterConfig() == FilterConfig(sensor_mount=[0, 0, 0])
