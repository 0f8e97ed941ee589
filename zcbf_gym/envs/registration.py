"""Gymnasium registration of the zcbf_gym environments.

:func:`register_envs` is called by ``import zcbf_gym`` whenever gymnasium is importable;
call it yourself only after removing the ids from ``gym.registry``. Gymnasium 1.x loads no
plugin entry points, so this import-time registration is what makes
``gym.make("zcbf_gym/Navigation-v0")`` work (``gym.make("zcbf_gym:zcbf_gym/Navigation-v0")``
imports the package itself).
"""

from __future__ import annotations

import gymnasium as gym

ENTRY_POINT = "zcbf_gym.envs.navigation:NavigationEnv"
MAX_EPISODE_STEPS = 3000  # 300 s at the default 0.1 s control period

#: Convenience ids: one per named layout, so ``gym.make`` needs no keyword arguments.
CONVENIENCE_IDS = {
    "zcbf_gym/NavigationRandom-v0": {"scenario": "random"},
    "zcbf_gym/NavigationPaperStatic1-v0": {"scenario": "paper-static-1"},
    "zcbf_gym/NavigationPaperStatic5-v0": {"scenario": "paper-static-5"},
    "zcbf_gym/NavigationPaperStatic10-v0": {"scenario": "paper-static-10"},
    "zcbf_gym/NavigationPaperStatic20-v0": {"scenario": "paper-static-20"},
    "zcbf_gym/NavigationPaperDynamic-v0": {"scenario": "paper-dynamic"},
}


def register_envs() -> None:
    """Register ``zcbf_gym/Navigation-v0`` and the convenience ids; safe to call twice."""
    ids = {"zcbf_gym/Navigation-v0": {}, **CONVENIENCE_IDS}
    for env_id, kwargs in ids.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point=ENTRY_POINT,
            max_episode_steps=MAX_EPISODE_STEPS,
            kwargs=kwargs,
        )
