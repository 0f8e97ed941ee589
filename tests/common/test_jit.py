"""JIT hygiene of zcbf_gym.common.jit: once the cache is warm, no process compiles again.

Each check runs the hot path (a short filtered env episode plus random-point scans through
LocalPerception, ``tests/support/jit_probe.py``) in fresh processes. A first process warms
the cache; every later one, whether a plain second process, a SubprocVecEnv worker (fork or
forkserver) or a Ray task, must report zero cache misses in ``kernel_stats()`` and have
loaded from the cache every signature it uses. A kernel that cannot be cached (numba warns
"cannot cache" and compiles each time) or whose argument types differ between processes
fails here.

The fast checks use the package's own cache (next to the sources, or ``NUMBA_CACHE_DIR``):
compiling every kernel from scratch takes about a minute, a cost the kernel tests of the
same run share when the cache is cold and nobody pays when it is warm. The slow check
repeats the cycle from an empty ``NUMBA_CACHE_DIR`` (a temporary directory), where the
first process must compile everything it uses exactly once.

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


def probe(mode: str, cache_dir: Path | None = None) -> object:
    """Run ``jit_probe.py MODE`` in a fresh interpreter; its JSON output.

    ``cache_dir`` becomes the child's ``NUMBA_CACHE_DIR``; ``None`` keeps this process's.
    """
    env = {**os.environ, "PYTHONPATH": str(PACKAGE_ROOT)}
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    done = subprocess.run(
        [sys.executable, str(PROBE), mode],
        env=env, capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def total(stats: Stats, key: str) -> int:
    return sum(s[key] for s in stats.values())


def used(stats: Stats) -> set[str]:
    return {name for name, s in stats.items() if s["signatures"]}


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


@pytest.fixture(scope="module")
def warm_stats() -> Stats:
    """Stats of a process that warmed the package's cache (compiling only if it was cold)."""
    return probe("episode")


def test_second_process_compiles_nothing(warm_stats: Stats) -> None:
    assert_served_by_cache(warm_stats, probe("episode"))


@pytest.mark.slow
def test_empty_cache_is_filled_once_then_serves(tmp_path: Path) -> None:
    first = probe("episode", tmp_path)
    # An empty cache serves nothing: every signature used was compiled here, once.
    assert total(first, "cache_hits") == 0
    assert total(first, "cache_misses") == total(first, "signatures")
    assert_served_by_cache(first, probe("episode", tmp_path))


@pytest.mark.slow
@pytest.mark.parametrize("start_method", ["fork", "forkserver"])
def test_subproc_vec_env_workers_compile_nothing(warm_stats: Stats, start_method: str) -> None:
    workers = probe(start_method)
    assert len(workers) == 2
    for stats in workers:
        assert_served_by_cache(warm_stats, stats)


@pytest.mark.slow
def test_ray_workers_compile_nothing(warm_stats: Stats) -> None:
    pytest.importorskip("ray", reason="the Ray check needs the 'distributed' extra")
    tasks = probe("ray")
    assert len(tasks) == 2
    for stats in tasks:
        assert_served_by_cache(warm_stats, stats)
