"""One way to compile the hot-path kernels: numba, lazily, with an on-disk cache.

Every compiled kernel of the package is declared with :func:`kernel`, so they all share
the same options and :func:`kernel_stats` can say what a process compiled and what it
loaded from the cache (the benchmarks print it; a test checks that a second process
compiles nothing).

Options, and why:
- ``cache=True``: the machine code is written next to the source (or to numba's user cache
  where that is read-only), so worker processes (SubprocVecEnv, Ray, a second run) load it
  instead of compiling again.
- ``error_model="numpy"``: division by zero gives inf/nan as in the numpy reference instead
  of raising, so both backends agree on degenerate input.
- no ``fastmath``: it reorders floating-point operations, and the kernels must agree with
  the numpy reference to 1e-9.
- no explicit signatures: compiling at import would cost every ``import zcbf_gym`` seconds.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numba

F = TypeVar("F", bound=Callable[..., Any])

_KERNELS: dict[str, Any] = {}


def kernel(function: F) -> F:
    """Compile ``function`` with numba in nopython mode on first call (cached on disk)."""
    dispatcher = numba.njit(cache=True, error_model="numpy")(function)
    _KERNELS[f"{function.__module__}.{function.__qualname__}"] = dispatcher
    return dispatcher  # type: ignore[return-value]


def kernel_stats() -> dict[str, dict[str, int]]:
    """Per declared kernel: signatures compiled in this process, cache hits and misses.

    A kernel not called yet has all three zero. A miss is a compilation (nothing usable
    was in the cache); a hit is a signature loaded from the cache.
    """
    stats = {}
    for name, dispatcher in _KERNELS.items():
        compile_stats = dispatcher.stats
        stats[name] = {
            "signatures": len(dispatcher.signatures),
            "cache_hits": sum(compile_stats.cache_hits.values()),
            "cache_misses": sum(compile_stats.cache_misses.values()),
        }
    return stats
