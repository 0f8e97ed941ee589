"""Hypothesis profiles of the fuzz suite: ``ci`` (default here) and ``long``.

``python -m pytest tests/fuzz`` runs the short, derandomized ``ci`` profile (the CI run:
the same examples every time, no deadline since the machine's load varies);
``python -m pytest tests/fuzz --hypothesis-profile=long`` runs >= 100,000 examples in
total, with a random seed (a fresh search each run; hypothesis prints the seed and the
minimal failing example). Each property takes :func:`fuzz_settings` ``(weight)``: its
share of the profile's ``max_examples`` (the slow ones, such as the MPC methods, less).
The profiles are applied per test, not loaded globally, so the rest of the suite keeps
its own settings.
"""

from __future__ import annotations

from hypothesis import HealthCheck, settings

_COMMON = {
    "deadline": None,
    "suppress_health_check": (HealthCheck.too_slow, HealthCheck.data_too_large),
    "print_blob": True,
    "database": None,  # no .hypothesis folder in the repo; a failure prints its blob
}
settings.register_profile("ci", max_examples=20, derandomize=True, **_COMMON)
# The weights of the properties sum to 34.1: 3,000 x 34.1 = 102,300 examples in "long".
settings.register_profile("long", max_examples=3_000, derandomize=False, **_COMMON)


def pytest_collection_modifyitems(items: list) -> None:
    """Fuzzed times jump by up to 1e6 s: the perception's slow-scan warning is expected."""
    import pytest

    expected = pytest.mark.filterwarnings("ignore:scans arrive:RuntimeWarning")
    for item in items:
        if "fuzz" in item.path.parts:
            item.add_marker(expected)
