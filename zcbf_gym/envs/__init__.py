"""Simulation: pymunk world, LiDAR, scenarios and the Gymnasium navigation env.

The env classes are loaded lazily (PEP 562) so that importing a light submodule such as
:mod:`zcbf_gym.envs.scenario` does not pull in pymunk, the LiDAR and the env.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "NavigationEnv": "zcbf_gym.envs.navigation",
    "RewardConfig": "zcbf_gym.envs.navigation",
    "Renderer": "zcbf_gym.envs.rendering",
    "EllipseOverlay": "zcbf_gym.envs.rendering",
    "CircleOverlay": "zcbf_gym.envs.rendering",
    "PolylineOverlay": "zcbf_gym.envs.rendering",
    "TextOverlay": "zcbf_gym.envs.rendering",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'zcbf_gym.envs' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
