"""ObservationLayout: field layout, normalization and the encode/decode round trip."""

import warnings

import numpy as np
import pytest

from zcbf_gym.common import ObservationLayout


@pytest.fixture
def layout() -> ObservationLayout:
    return ObservationLayout(num_beams=6, range_max=3.5, goal_range=10.0, v_max=0.22, w_max=2.84)


def test_encode_normalizes_and_marks_invalid_beams_free(layout):
    ranges = np.array([1.75, np.inf, np.nan, 0.05, 3.5, -np.inf])
    obs = layout.encode(ranges, 0.12, np.array([20.0, -3.0]), np.array([0.11, -5.0]))
    assert obs.dtype == np.float32 and obs.shape == (layout.size,)
    np.testing.assert_allclose(obs[layout.scan_slice], [0.5, 1, 1, 1, 1, 1])
    np.testing.assert_allclose(obs[layout.goal_slice], [1.0, -0.3], rtol=1e-6)
    np.testing.assert_allclose(obs[layout.velocity_slice], [0.5, -1.0], rtol=1e-6)
    assert np.all(obs >= layout.low()) and np.all(obs <= layout.high())


def test_encode_into_garbage_buffer_is_clean(layout):
    """Stale bytes in ``out`` (here NaNs) must not leak into the result or warn."""
    out = np.full(layout.size, np.nan, dtype=np.float32)
    ranges = np.array([np.nan, 1.0, np.inf, 2.0, 0.0, 3.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        obs = layout.encode(ranges, 0.12, np.zeros(2), np.zeros(2), out=out)
    assert obs is out and np.all(np.isfinite(obs))


def test_decode_round_trip(layout):
    ranges = np.array([0.5, 1.0, np.inf, 2.0, 3.0, 3.4])
    goal, velocity = np.array([2.5, -1.25]), np.array([-0.1, 1.0])
    obs = layout.encode(ranges, 0.12, goal, velocity)
    np.testing.assert_allclose(layout.decode_goal(obs), goal, rtol=1e-6)
    np.testing.assert_allclose(layout.decode_velocity(obs), velocity, rtol=1e-6)
    np.testing.assert_allclose(layout.decode_ranges(obs), ranges, rtol=1e-6)
    batch = np.stack([obs, obs])
    assert layout.decode_goal(batch).shape == (2, 2)


@pytest.mark.parametrize("field", ["range_max", "goal_range", "v_max", "w_max"])
def test_invalid_settings_name_the_field(field):
    kwargs = dict(num_beams=4, range_max=3.5, goal_range=10.0, v_max=0.22, w_max=2.84)
    kwargs[field] = -1.0
    with pytest.raises(ValueError, match=field):
        ObservationLayout(**kwargs)
