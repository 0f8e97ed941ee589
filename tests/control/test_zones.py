"""Buffer-zone activation, the blending weight and the stuck detector."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zcbf_gym.control.zones import BLEND_PROFILES, StuckDetector, activate_zones, blend_weight

WIDTH = 0.2


@pytest.mark.parametrize("profile", BLEND_PROFILES)
def test_blend_weight_limits_and_continuity(profile: str) -> None:
    assert blend_weight(np.array([-1.0, -1e-12, 0.0]), WIDTH, profile).tolist() == [0, 0, 0]
    assert blend_weight(np.array([WIDTH, WIDTH + 1e-12, 5.0]), WIDTH, profile).tolist() == [1] * 3
    # Continuity at both ends of [0, d_k] and in between: small steps give small changes.
    h = np.linspace(-0.1, 0.3, 40001)
    rho = blend_weight(h, WIDTH, profile)
    assert np.max(np.abs(np.diff(rho))) < 2e-4


@pytest.mark.parametrize("profile", BLEND_PROFILES)
@settings(max_examples=200, deadline=None)
@given(x=st.floats(-0.5, 0.5), y=st.floats(-0.5, 0.5))
def test_blend_weight_is_monotone(profile: str, x: float, y: float) -> None:
    lo, hi = sorted((x, y))
    rho = blend_weight(np.array([lo, hi]), WIDTH, profile)
    assert 0.0 <= rho[0] <= rho[1] <= 1.0
    if 1e-6 < lo < hi - 1e-6 < WIDTH - 2e-6:
        assert rho[0] < rho[1]  # strictly increasing inside the buffer (above underflow)


def test_smoothstep_is_flat_at_the_ends() -> None:
    eps = 1e-4
    rho = blend_weight(np.array([eps, WIDTH - eps]), WIDTH, "smoothstep")
    assert rho[0] < 1e-6 and 1 - rho[1] < 1e-6
    assert blend_weight(np.array([eps]), WIDTH, "linear")[0] == pytest.approx(eps / WIDTH)


def test_unknown_profile_is_rejected() -> None:
    with pytest.raises(ValueError, match="blend profile"):
        blend_weight(np.zeros(1), WIDTH, "cubic")


def test_activation_shifts_activates_and_keeps_unsafe_obstacles_active() -> None:
    h = np.array([0.5, 0.3, 0.2, 0.1, 0.0, -0.05])
    zones = activate_zones(h, margin=0.1, width=0.2, profile="linear")
    np.testing.assert_allclose(zones.h_hat, h - 0.1)
    # h_hat = 0.4 is outside the buffer; 0.2 is its outer edge; h < 0 (h_hat < -c_k) stays on.
    assert zones.active.tolist() == [False, True, True, True, True, True]
    np.testing.assert_allclose(zones.rho, [1.0, 1.0, 0.5, 0.0, 0.0, 0.0])
    assert zones.rho_bar == 0.0
    assert activate_zones(np.array([0.25, 0.2]), 0.1, 0.2, "linear").rho_bar == pytest.approx(0.5)
    assert activate_zones(np.array([1.0]), 0.1, 0.2).rho_bar == 1.0
    assert activate_zones(np.zeros(0), 0.1, 0.2).rho_bar == 1.0


def _detector() -> StuckDetector:
    return StuckDetector(stuck_distance=0.1, tolerance=0.02, skip_time=1.0, hold_time=2.0)


ON_BOUNDARY = np.array([0.005])


def test_standing_still_without_overriding_never_triggers() -> None:
    detector = _detector()
    for k in range(100):
        assert not detector.update(np.zeros(2), 0.1 * k, ON_BOUNDARY, overriding=False)
    assert detector.num_logged == 0


def test_blocked_in_place_triggers_after_the_skip_time() -> None:
    detector = _detector()
    results = [detector.update(np.zeros(2), 0.1 * k, ON_BOUNDARY, True) for k in range(15)]
    first = results.index(True)
    assert first == 10  # the first entry is 1.0 s old at t = 1.0 s
    assert detector.engaged


def test_sliding_along_a_boundary_does_not_trigger_but_returning_does() -> None:
    detector = _detector()
    # 0.2 m/s along x: after 1 s (the skip time) the oldest entries are 0.2 m away.
    for k in range(30):
        assert not detector.update(np.array([0.02 * k, 0.0]), 0.1 * k, ON_BOUNDARY, True)
    # Coming back near an old blocked position (Fig. 4a's oscillation) triggers.
    assert detector.update(np.array([0.21, 0.03]), 3.0, ON_BOUNDARY, True)


def test_away_from_the_boundary_nothing_is_logged() -> None:
    detector = _detector()
    for k in range(30):
        assert not detector.update(np.zeros(2), 0.1 * k, np.array([0.05]), True)
    assert detector.num_logged == 0


def test_hold_ends_after_hold_time_or_when_leaving_every_zone() -> None:
    detector = _detector()
    t = 0.0
    while not detector.update(np.zeros(2), t, ON_BOUNDARY, True):
        t += 0.1
    engaged_at = t
    # Held while in a zone (even off the boundary and not overriding) ...
    t += 0.1
    while t < engaged_at + 2.0 - 1e-9:
        assert detector.update(np.array([0.5, 0.0]), t, np.array([0.15]), False)
        t += 0.1
    # ... and released after hold_time, with the log cleared.
    assert not detector.update(np.array([0.5, 0.0]), t, np.array([0.15]), False)
    assert detector.num_logged == 0 and not detector.engaged

    detector.reset()
    t = 0.0
    while not detector.update(np.zeros(2), t, ON_BOUNDARY, True):
        t += 0.1
    assert not detector.update(np.zeros(2), t + 0.1, np.zeros(0), False)  # left every zone
    assert not detector.engaged


def test_release_disengages_at_once_and_clears_the_log() -> None:
    detector = _detector()
    t = 0.0
    while not detector.update(np.zeros(2), t, ON_BOUNDARY, True):
        t += 0.1
    assert detector.engaged and detector.engaged_since == pytest.approx(t)
    detector.release()
    assert not detector.engaged and detector.engaged_since is None
    assert detector.num_logged == 0
    # The same blocked place is logged afresh, not compared with the cleared entries.
    assert not detector.update(np.zeros(2), t + 0.1, ON_BOUNDARY, True)


def test_time_going_backwards_clears_the_log() -> None:
    detector = _detector()
    for k in range(5):
        detector.update(np.zeros(2), 10.0 + 0.1 * k, ON_BOUNDARY, True)
    assert detector.num_logged == 5
    assert not detector.update(np.zeros(2), 0.0, ON_BOUNDARY, True)
    assert detector.num_logged == 1


def _engagements(times: np.ndarray) -> list[bool]:
    detector = StuckDetector(0.1, 0.02, skip_time=1.0, hold_time=2.0)
    return [detector.update(np.zeros(2), float(t), np.array([0.0]), True) for t in times]


def test_spans_of_exactly_a_threshold_count_alike_in_simulation_and_ros_time() -> None:
    # Simulated stamps sum the 0.1 s period (1.1 - 1.0 < 0.1 in floats); ROS stamps near
    # 1.7e9 s, made relative as the filter does, are off by up to 2.4e-7 s. Without the
    # allowance the backup engaged at step 11 in simulation but at step 10 in ROS time.
    simulated = np.cumsum(np.full(80, 0.1)) - 0.1
    reference = _engagements(np.arange(80) / 10.0)
    assert reference.index(True) == 10  # stuck for exactly skip_time
    for origin in (0.0, 1.7e9, 1.7e9 + 0.05):
        relative = (simulated + origin) - (simulated[0] + origin)
        assert _engagements(relative) == reference
