"""The compiled radial CBF rows agree with the numpy reference (barriers.cbf_rows)."""

from __future__ import annotations

import numpy as np
import pytest

from zcbf_gym.control.barriers import cbf_rows
from zcbf_gym.control.kernels import radial_cbf_rows


def random_case(rng: np.random.Generator, n: int) -> tuple[np.ndarray, ...]:
    pose = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-np.pi, np.pi)])
    ellipses = np.column_stack((
        rng.uniform(-3, 3, n), rng.uniform(-3, 3, n), rng.uniform(0.02, 1.0, n),
        rng.uniform(0.02, 1.0, n), rng.uniform(-np.pi, np.pi, n),
    ))  # fmt: skip
    return pose, ellipses, rng.normal(0.0, 0.3, (n, 5))


@pytest.mark.parametrize("n", [0, 1, 20, 200])
def test_kernel_matches_the_reference_within_1e_9(n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        pose, ellipses, rates = random_case(rng, n)
        clearance, lookahead = rng.uniform(0.0, 0.4), rng.uniform(0.0, 0.2)
        reference = cbf_rows(pose, ellipses, rates, clearance, lookahead, "radial")
        value, lg, eps = radial_cbf_rows(pose, ellipses, rates, clearance, lookahead)
        assert value.shape == (n,) and lg.shape == (n, 2) and eps.shape == (n,)
        np.testing.assert_allclose(value, reference.value, rtol=0, atol=1e-9)
        np.testing.assert_allclose(lg, reference.lg, rtol=0, atol=1e-9)
        np.testing.assert_allclose(eps, reference.eps, rtol=0, atol=1e-9)


def test_degenerate_and_broken_tracks_agree_with_the_reference():
    pose = np.array([1.0, 0.5, 0.3])
    lookahead = 0.05
    z = pose[:2] + lookahead * np.array([np.cos(0.3), np.sin(0.3)])
    ellipses = np.array([
        [z[0], z[1], 0.4, 0.2, 0.7],  # centred on the look-ahead point
        [np.nan, 0.0, 0.2, 0.2, 0.0],  # a broken track
        [2.0, 0.0, 0.0, 0.0, 0.0],  # zero semi-axes
    ])  # fmt: skip
    rates = np.ones((3, 5))
    with np.errstate(all="ignore"):
        reference = cbf_rows(pose, ellipses, rates, 0.2, lookahead, "radial")
    value, lg, eps = radial_cbf_rows(pose, ellipses, rates, 0.2, lookahead)
    np.testing.assert_allclose(value, reference.value, rtol=0, atol=1e-9)
    np.testing.assert_allclose(lg, reference.lg, rtol=0, atol=1e-9)
    np.testing.assert_allclose(eps, reference.eps, rtol=0, atol=1e-9)
    assert value[0] == pytest.approx(-0.2 - 0.2)  # -b - clearance at the centre


def test_rollouts_match_the_python_reference_within_1e_9():
    from dataclasses import replace

    from zcbf_gym.common import ROBOT_PRESETS
    from zcbf_gym.control.mpc_config import MPCConfig
    from zcbf_gym.control.mpc_guess import pursuit_plan, rollout

    robot = ROBOT_PRESETS["turtlebot3_burger"]
    rng = np.random.default_rng(3)
    for reverse_weight in (0.0, 10.0):
        numba_config = MPCConfig(reverse_weight=reverse_weight, backend="numba")
        numpy_config = replace(numba_config, backend="numpy")
        for _ in range(30):
            pose = np.array([*rng.uniform(-2, 2, 2), rng.uniform(-np.pi, np.pi)])
            goal = rng.uniform(-4, 4, 2)
            inputs = np.column_stack((rng.uniform(-0.1, 0.22, 20), rng.uniform(-2.8, 2.8, 20)))
            inputs[::5, 1] = 0.0  # the straight-line branch
            np.testing.assert_allclose(rollout(pose, inputs, 0.1, "numba"),
                                       rollout(pose, inputs, 0.1), rtol=0, atol=1e-9)  # fmt: skip
            compiled = pursuit_plan(robot, numba_config, pose, goal)
            reference = pursuit_plan(robot, numpy_config, pose, goal)
            for got, want in zip(compiled, reference, strict=True):
                np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
