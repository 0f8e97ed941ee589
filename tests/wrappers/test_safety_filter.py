"""SafetyFilterWrapper: spaces, info keys, reset, vector envs, overlays, injected filters
(the learned-CBF baseline), and sensor wrappers below it."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from support.filter_cases import DISC_AHEAD

import zcbf_gym
from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.wrappers import FILTER_INFO_KEYS, SafetyFilterWrapper

gym.register_envs(zcbf_gym)


def make(method: str = "cbf-zone", **kwargs) -> SafetyFilterWrapper:
    env = gym.make("zcbf_gym/Navigation-v0", scenario=DISC_AHEAD, **kwargs)
    return SafetyFilterWrapper(env, method=method)


def test_spaces_unchanged_and_info_keys_fixed():
    env = make()
    assert env.observation_space == env.env.observation_space
    assert env.action_space == env.env.action_space
    _, info = env.reset(seed=0)
    reset_shapes = {k: np.shape(info[k]) for k in FILTER_INFO_KEYS}
    _, _, _, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
    assert {k: np.shape(info[k]) for k in FILTER_INFO_KEYS} == reset_shapes
    assert info["filter_action_nominal"].dtype == np.float32
    assert info["filter_mode"] in ("goal-seeking", "exploration", "backup")
    assert info["filter_n_tracks"] >= 1  # the disc (and walls) are seen


def test_straight_at_a_disc_never_collides_and_the_filter_intervenes():
    env = make()
    env.reset(seed=0)
    intervened = False
    for _ in range(150):
        _, _, terminated, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        assert not info["collision"] and info["min_clearance"] > 0.0
        intervened |= info["filter_intervened"]
        assert terminated is False or info["is_success"]
    assert intervened
    np.testing.assert_array_less(np.abs(info["filter_action_safe"]), 1.0 + 1e-6)


def test_reset_forgets_tracks():
    env = make()
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros(2, dtype=np.float32))
    assert env.last_diagnostics is not None
    _, info = env.reset(seed=1)
    assert env.last_diagnostics is None and info["filter_status"] == "reset"
    _, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
    assert info["filter_status"] == "ok"


@pytest.mark.parametrize("bad", [np.array([np.nan, 0.0]), np.zeros(3)])
def test_bad_actions_raise(bad):
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(bad)


def test_rejects_unknown_method_and_foreign_envs():
    with pytest.raises(ValueError, match="method"):
        make(method="magic")
    with pytest.raises(TypeError, match="navigation env"):
        SafetyFilterWrapper(gym.make("CartPole-v1"))


def test_none_method_passes_the_action_through():
    env = make(method="none")
    env.reset(seed=0)
    action = np.array([0.5, -0.25], dtype=np.float32)
    _, _, _, _, info = env.step(action)
    np.testing.assert_allclose(info["filter_action_safe"], action, atol=1e-7)
    assert not info["filter_intervened"]


def test_overlays_are_drawn_when_rendering():
    env = make(render_mode="rgb_array")
    env.reset(seed=0)
    plain = env.render()
    env.step(np.zeros(2, dtype=np.float32))
    base = env.unwrapped
    assert "safety_filter" in base._scene.overlays
    with_overlay = env.render()
    assert with_overlay.shape == plain.shape
    assert np.any(with_overlay != plain)


def test_make_vec_with_the_wrapper_stacks_filter_info():
    envs = gym.make_vec(
        "zcbf_gym/Navigation-v0",
        num_envs=2,
        vectorization_mode="sync",
        wrappers=[SafetyFilterWrapper],
        scenario=DISC_AHEAD,
    )
    envs.reset(seed=0)
    _, _, _, _, info = envs.step(np.zeros((2, 2), dtype=np.float32))
    assert info["filter_action_safe"].shape == (2, 2)
    assert info["filter_n_tracks"].shape == (2,)
    envs.close()


def test_a_ready_filter_can_be_injected():
    from zcbf_gym.control.filter import SafetyFilter

    inner = gym.make("zcbf_gym/Navigation-v0", scenario=DISC_AHEAD)
    ready = SafetyFilter(inner.unwrapped.robot, method="cbf-all")
    env = SafetyFilterWrapper(inner, safety_filter=ready)
    assert env.safety_filter is ready and env.method == "cbf-all"
    with pytest.raises(ValueError, match="not both"):
        SafetyFilterWrapper(inner, method="cbf-all", safety_filter=ready)


def test_the_learned_cbf_filter_runs_behind_the_wrapper_with_the_same_info():
    from zcbf_gym.control.filter_diagnostics import FILTER_STATUSES
    from zcbf_gym.control.learned_cbf import LearnedCBFConfig, LearnedCBFFilter

    reference = make()
    _, reference_info = reference.reset(seed=0)
    _, reference_info = reference.step(np.array([1.0, 0.0], dtype=np.float32))[::4]
    inner = gym.make("zcbf_gym/Navigation-v0", scenario=DISC_AHEAD)
    learned = LearnedCBFFilter(inner.unwrapped.robot, LearnedCBFConfig(controller="qp"))
    env = SafetyFilterWrapper(inner, safety_filter=learned)
    assert env.safety_filter is learned and env.method == "nmpc-cbf"
    env.reset(seed=0)
    modes = set()
    for _ in range(70):  # 1.54 m at full speed: into the disc (its surface 1.2 m ahead)
        _, _, _, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        assert {k: np.shape(info[k]) for k in FILTER_INFO_KEYS} == {
            k: np.shape(reference_info[k]) for k in FILTER_INFO_KEYS
        }
        assert info["filter_status"] in FILTER_STATUSES and not info["collision"]
        expected = inner.unwrapped.robot.input_to_action(env.last_diagnostics.u_safe)
        np.testing.assert_allclose(info["filter_action_safe"], expected, rtol=1e-6)
        modes.add(info["filter_mode"])
    assert modes == {"goal-seeking", "exploration"}  # free at first, then the QP slows it


def test_an_object_without_the_filter_protocol_is_refused():
    inner = gym.make("zcbf_gym/Navigation-v0", scenario=DISC_AHEAD)
    with pytest.raises(TypeError, match=r"filter protocol.*got str"):
        SafetyFilterWrapper(inner, safety_filter="cbf-zone")


class _Blindfold(gym.Wrapper):
    """A user's sensor wrapper: every beam returns nothing (``+inf``)."""

    @property
    def scan(self) -> LaserScan:
        scan = self.env.unwrapped.scan
        return dataclasses.replace(scan, ranges=np.full_like(scan.ranges, np.inf))


def test_a_scan_altering_wrapper_below_is_what_the_filter_sees():
    blind = SafetyFilterWrapper(_Blindfold(gym.make("zcbf_gym/Navigation-v0", scenario=DISC_AHEAD)))
    seeing = make()
    for env in (blind, seeing):
        env.reset(seed=0)
    _, _, _, _, blind_info = blind.step(np.array([1.0, 0.0], dtype=np.float32))
    _, _, _, _, seeing_info = seeing.step(np.array([1.0, 0.0], dtype=np.float32))
    assert seeing_info["filter_n_tracks"] >= 1 and blind_info["filter_n_tracks"] == 0


@pytest.mark.parametrize(("model", "method"), [("radial", "cbf-zone"), ("exact", "mpc-all")])
def test_zone_outlines_are_level_sets_of_the_configured_barrier(model: str, method: str):
    from zcbf_gym.control.barriers import get_barrier
    from zcbf_gym.control.config import FilterConfig
    from zcbf_gym.wrappers.overlays import filter_overlays

    config = FilterConfig(distance_model=model)
    env = SafetyFilterWrapper(gym.make("zcbf_gym/Navigation-v0", scenario=DISC_AHEAD), config,
                              method=method)  # fmt: skip
    env.reset(seed=0)
    env.step(np.zeros(2, dtype=np.float32))
    diagnostics = env.last_diagnostics
    ellipses = diagnostics.perception.ellipses
    levels = config.zone_edges() if method.endswith("-zone") else (0.0,)
    lines = [item for item in filter_overlays(env, diagnostics) if hasattr(item, "points")]
    assert len(lines) == len(levels) * len(ellipses) > 0
    clearance = config.lookahead_clearance(env.unwrapped.robot.radius)
    for index, line in enumerate(lines):
        ellipse, level = ellipses[index % len(ellipses)], levels[index // len(ellipses)]
        h = get_barrier(model).values_at(np.array(line.points), ellipse, clearance)
        np.testing.assert_allclose(h, level, atol=1e-9)
    env.close()


class _ForwardingBlindfold(gym.Wrapper):
    """A sensor wrapper that makes its ``scan`` up in ``__getattr__`` (no class attribute)."""

    def __getattr__(self, name: str):
        if name == "scan":
            scan = self.env.unwrapped.scan
            return dataclasses.replace(scan, ranges=np.full_like(scan.ranges, np.inf))
        raise AttributeError(name)


class _LateStamps(gym.Wrapper):
    """Stamps every scan 10 s in the past, from an instance attribute set at reset."""

    def reset(self, **kwargs):
        result = self.env.reset(**kwargs)
        self.scan_time = self.env.unwrapped.sim_time - 10.0
        return result

    def step(self, action):
        result = self.env.step(action)
        self.scan_time = self.env.unwrapped.sim_time - 10.0
        return result


def test_a_wrapper_below_answering_in_getattr_is_read_every_step():
    inner = _ForwardingBlindfold(gym.make("zcbf_gym/Navigation-v0", scenario=DISC_AHEAD))
    blind = SafetyFilterWrapper(inner)
    blind.reset(seed=0)
    for _ in range(3):
        _, _, _, _, info = blind.step(np.array([1.0, 0.0], dtype=np.float32))
        assert info["filter_n_tracks"] == 0


def test_a_stamp_a_wrapper_below_sets_after_construction_is_read_after_reset():
    late = SafetyFilterWrapper(_LateStamps(gym.make("zcbf_gym/Navigation-v0", scenario=DISC_AHEAD)))
    late.reset(seed=0)
    _, _, _, _, info = late.step(np.array([1.0, 0.0], dtype=np.float32))
    assert info["filter_status"] == "stale-scan-brake"
    assert late.last_diagnostics.scan_age == pytest.approx(10.0)
