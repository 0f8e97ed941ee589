"""Fixtures for perception tests: analytic synthetic scans and the recorded bag's scans.

Synthetic scans ray-cast circles and (rotated) boxes in closed form with numpy
(``tests/support/scan_cases.py``), so the perception tests need neither the simulator nor
pymunk. Real scans come from
``../shared/data/demo_stationary_simple_environment.bag`` (see ``../shared/data/README.md``).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from support.scan_cases import Box, Circle, random_scene, ray_cast
from support.shared_data import require_recording

from zcbf_gym.common.laser_scan import LaserScan

BAG_PATH = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
BAG_FILE = BAG_PATH / "demo_stationary_simple_environment.bag"


@pytest.fixture
def scan_of() -> Callable[..., LaserScan]:
    """The analytic ray caster :func:`ray_cast`."""
    return ray_cast


@pytest.fixture
def scene_of() -> Callable[..., list[Circle | Box]]:
    """The random scene generator :func:`random_scene`."""
    return random_scene


@pytest.fixture(scope="session")
def real_scans() -> list[LaserScan]:
    """All 1265 LaserScans of the recorded bag (512 beams each).

    Skips where ``../shared/data`` is absent; fails instead when the environment variable
    ``CI`` is set, so a CI run cannot silently lose the real-data tests.
    """
    require_recording(BAG_FILE)
    from zcbf_gym.perception.rosbag import read_laser_scans

    scans = [scan for _, scan in read_laser_scans(BAG_FILE, topic="/scan")]
    assert len(scans) == 1265 and all(scan.num_beams == 512 for scan in scans)
    return scans
