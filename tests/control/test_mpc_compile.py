"""The compiled NLP functions: same numbers as the interpreted ones, cached, optional."""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np
import pytest

from zcbf_gym.common import ROBOT_PRESETS
from zcbf_gym.control import mpc_compile
from zcbf_gym.control.mpc import MPCConfig, SafeMPC

ROBOT = ROBOT_PRESETS["turtlebot3_burger"]
# A small problem: its C compiles in about a second.
CONFIG = MPCConfig(horizon=4, tolerance=1e-4)
OBSTACLE = np.tile([0.5, 0.05, 0.1, 0.08, 0.3], (CONFIG.horizon + 1, 1))[None]


def solve_path(mpc: SafeMPC, steps: int = 6) -> list:
    solutions = []
    for k in range(steps):
        pose = np.array([0.03 * k, 0.0, 0.0])
        solutions.append(mpc.solve(pose, np.array([1.5, 0.0]), np.zeros(2), OBSTACLE, 0.155))
    return solutions


needs_compiler = pytest.mark.skipif(mpc_compile.shutil.which("gcc") is None,
                                    reason="needs a C compiler")  # fmt: skip


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv(mpc_compile.CACHE_VARIABLE, str(tmp_path))
    return tmp_path


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A cache holding CONFIG's build at one slot (built once for the module's tests)."""
    directory = tmp_path_factory.mktemp("mpc_cache")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv(mpc_compile.CACHE_VARIABLE, str(directory))
        assert SafeMPC(ROBOT, replace(CONFIG, jit=True), max_obstacles=1).compiled
    return directory


@needs_compiler
def test_compiled_solver_gives_the_interpreted_numbers_bit_for_bit(built, monkeypatch) -> None:
    monkeypatch.setenv(mpc_compile.CACHE_VARIABLE, str(built))
    compiled = SafeMPC(ROBOT, CONFIG, max_obstacles=1)
    assert compiled.compiled
    monkeypatch.setenv(mpc_compile.CACHE_VARIABLE, "off")
    interpreted = SafeMPC(ROBOT, CONFIG, max_obstacles=1)
    assert not interpreted.compiled
    for fast, reference in zip(solve_path(compiled), solve_path(interpreted), strict=True):
        assert fast.success and fast.iterations == reference.iterations
        np.testing.assert_array_equal(fast.inputs, reference.inputs)
        np.testing.assert_array_equal(fast.states, reference.states)


@needs_compiler
def test_a_cached_build_is_used_without_jit_and_other_structures_are_not(
    built, monkeypatch
) -> None:
    monkeypatch.setenv(mpc_compile.CACHE_VARIABLE, str(built))
    assert SafeMPC(ROBOT, CONFIG, max_obstacles=1).compiled  # loaded, not built
    assert not SafeMPC(ROBOT, CONFIG, max_obstacles=2).compiled  # another key, not built
    assert not SafeMPC(ROBOT, replace(CONFIG, dcbf_decay=0.3), max_obstacles=1).compiled
    assert len(list(built.glob("*.so"))) == 1


def test_without_a_cache_or_a_compiler_the_interpreted_solver_runs(
    cache, monkeypatch, caplog
) -> None:
    monkeypatch.setenv(mpc_compile.CACHE_VARIABLE, "off")
    assert not SafeMPC(ROBOT, replace(CONFIG, jit=True), max_obstacles=1).compiled
    monkeypatch.setenv(mpc_compile.CACHE_VARIABLE, str(cache))
    monkeypatch.setenv("CC", "false")  # a compiler that always fails
    with caplog.at_level(logging.WARNING, logger=mpc_compile.__name__):
        mpc = SafeMPC(ROBOT, replace(CONFIG, jit=True), max_obstacles=1)
    assert not mpc.compiled
    assert "could not build" in caplog.text
    assert not list(cache.glob("*.json"))  # nothing half-written marks a build complete
    assert all(solution.success for solution in solve_path(mpc, steps=2))


def test_the_key_follows_the_problem_not_the_instance() -> None:
    key = SafeMPC(ROBOT, CONFIG, max_obstacles=1)._problem.cache_key
    assert key == SafeMPC(ROBOT, replace(CONFIG, jit=True), max_obstacles=1)._problem.cache_key
    assert key != SafeMPC(ROBOT, replace(CONFIG, horizon=5), max_obstacles=1)._problem.cache_key
    assert key.isidentifier()
