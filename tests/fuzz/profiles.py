"""Per-property example budgets on top of the active fuzz profile (see conftest.py)."""

from __future__ import annotations

from hypothesis import settings

FUZZ_PROFILES = ("ci", "long")


def fuzz_settings(weight: float = 1.0) -> settings:
    """The active fuzz profile (``ci`` unless ``long`` was chosen) with ``weight`` times
    its ``max_examples`` (at least 1)."""
    name = settings.get_current_profile_name()
    profile = settings.get_profile(name if name in FUZZ_PROFILES else "ci")
    return settings(profile, max_examples=max(1, round(profile.max_examples * weight)))
