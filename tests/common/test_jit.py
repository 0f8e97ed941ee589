"""JIT hygiene of zcbf_gym.common.jit: once the cache is warm, no process compiles again.

Each check runs the hot path (a short filtered env episode plus random-point scans through
LocalPerception, ``tests/support/jit_probe.py``) in fresh processes that share one
``NUMBA_CACHE_DIR`` (a temporary directory, so the test neither depends on nor pollutes the
user's cache). A first process fills the cache; every later one, whether a plain second
process, a SubprocVecEnv worker (fork or forkserver) or a Ray task, must report zero cache
misses in ``kernel_stats()`` and load every signature the first one compiled. A kernel that
cannot be cached (numba warns "cannot cache" and compiles each time) or whose argument types
differ between processes fails here.

While no kernel exists the checks hold trivially (nothing declared, nothing compiled); they
start to bite with the first kernel declared with ``zcbf_gym.common.jit.kernel``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import zcbf_gym

PROBE = Path(__file__).resolve().parents[1] / "support" / "jit_probe.py"
# The children import the same copy of the package as this process (a worktree or the
# editable install), whatever directory they start in.
PACKAGE_ROOT = Path(zcbf_gym.__file__).resolve().parents[1]

Stats = dict[str, dict[str, int]]


def probe(mode: str, cache_dir: Path) -> object:
    """Run ``jit_probe.py MODE`` in a fresh interpreter; its JSON output."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir), "PYTHONPATH": str(PACKAGE_ROOT)}
    done = subprocess.run(
        [sys.executable, str(PROBE), mode],
        env=env, capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def total(stats: Stats, key: str) -> int:
    return sum(s[key] for s in stats.values())


def used(stats: Stats) -> set[str]:
    return {name for name, s in stats.items() if s["signatures"]}


@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Stats]:
    """A cache directory filled by one process, and that process's stats."""
    cache_dir = tmp_path_factory.mktemp("numba_cache")
    return cache_dir, probe("episode", cache_dir)


def assert_served_by_cache(first: Stats, later: Stats) -> None:
    """``later`` compiled nothing and loaded from the cache whatever it called.

    The two sets of kernels used need not be equal: a kernel called only from another
    kernel is compiled with its caller in the first process, but a later process loads
    the caller whole and never compiles (nor loads) the callee on its own.
    """
    assert total(later, "cache_misses") == 0, {k: s for k, s in later.items() if s["cache_misses"]}
    for name, stats in later.items():
        assert stats["cache_hits"] == stats["signatures"], (name, stats)
    assert used(later) <= used(first)
    if total(first, "signatures"):
        assert total(later, "cache_hits") > 0


def test_first_process_compiles_every_kernel_it_uses(warm_cache: tuple[Path, Stats]) -> None:
    _, first = warm_cache
    # An empty cache serves nothing: every signature used was compiled here, once.
    assert total(first, "cache_hits") == 0
    assert total(first, "cache_misses") == total(first, "signatures")


def test_second_process_compiles_nothing(warm_cache: tuple[Path, Stats]) -> None:
    cache_dir, first = warm_cache
    assert_served_by_cache(first, probe("episode", cache_dir))


@pytest.mark.slow
def test_forked_subproc_vec_env_workers_compile_nothing(warm_cache: tuple[Path, Stats]) -> None:
    cache_dir, first = warm_cache
    workers = probe("fork", cache_dir)
    assert len(workers) == 2
    for stats in workers:
        assert_served_by_cache(first, stats)


@pytest.mark.slow
def test_forkserver_subproc_vec_env_workers_compile_nothing(
    warm_cache: tuple[Path, Stats],
) -> None:
    cache_dir, first = warm_cache
    for stats in probe("forkserver", cache_dir):
        assert_served_by_cache(first, stats)


@pytest.mark.slow
def test_ray_workers_compile_nothing(warm_cache: tuple[Path, Stats]) -> None:
    pytest.importorskip("ray", reason="the Ray check needs the 'distributed' extra")
    cache_dir, first = warm_cache
    tasks = probe("ray", cache_dir)
    assert len(tasks) == 2
    for stats in tasks:
        assert_served_by_cache(first, stats)
