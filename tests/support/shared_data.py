"""The real recordings in ``../shared/data``, for the tests that read them."""

from __future__ import annotations

import os
from pathlib import Path

import pytest


def require_recording(path: Path) -> Path:
    """``path`` if it exists; else skip the test, or fail it where the environment variable
    ``CI`` is set, so a CI run cannot silently lose its real-data tests."""
    if not path.exists():
        reason = f"recorded scans not available: {path} is missing"
        if os.environ.get("CI"):
            pytest.fail(f"{reason} (CI is set, so this is an error)")
        pytest.skip(reason)
    return path
