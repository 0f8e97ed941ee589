"""Local perception (Algorithm 1): LiDAR scan + pose -> tracked obstacle ellipses.

``LocalPerception`` is the entry point; ``read_laser_scans`` replays recorded bags (needs
the optional ``rosbags`` package, imported only when called).
"""

from zcbf_gym.perception.config import PerceptionConfig
from zcbf_gym.perception.free_space import FreeSpaceConfig
from zcbf_gym.perception.pipeline import LocalPerception
from zcbf_gym.perception.rosbag import read_laser_scans
from zcbf_gym.perception.types import Ellipse, PerceptionResult, Track

__all__ = [
    "Ellipse",
    "FreeSpaceConfig",
    "LocalPerception",
    "PerceptionConfig",
    "PerceptionResult",
    "Track",
    "read_laser_scans",
]
