"""Child-process side of ``tests/common/test_jit.py``: run the hot path, print JIT counters.

Run as a script (``python tests/support/jit_probe.py MODE``) with ``NUMBA_CACHE_DIR`` and
``PYTHONPATH`` set by the test; it prints one JSON line. Modes:

- ``episode``: one short filtered episode in this process; prints its ``kernel_stats()``.
- ``fork`` / ``forkserver``: the same episode in two stable-baselines3 SubprocVecEnv
  workers started that way; prints each worker's stats (the parent runs no kernel).
- ``ray``: the same episode as two tasks of a local Ray instance; prints each task's stats.

The episode is the same everywhere (same layout, seed and actions), so every process calls
the kernels with the same argument types: a warm cache must then serve all of them.
"""

from __future__ import annotations

import json
import sys
from typing import Any

import gymnasium as gym
import numpy as np

import zcbf_gym  # noqa: F401  (registers the env)
from zcbf_gym.common.jit import kernel_stats
from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.perception import LocalPerception
from zcbf_gym.wrappers import SafetyFilterWrapper

ENV_ID = "zcbf_gym/Navigation-v0"
LAYOUT = "paper-dynamic"  # moving obstacles: the Kalman and dynamic-CBF paths run too
STEPS = 12
ACTION = np.array([1.0, 0.2], dtype=np.float32)


class StatsWrapper(gym.Wrapper):
    """Filtered env whose ``kernel_stats`` method SubprocVecEnv's ``env_method`` can call."""

    def kernel_stats(self) -> dict[str, dict[str, int]]:
        return kernel_stats()


def make_env() -> gym.Env:
    return StatsWrapper(SafetyFilterWrapper(gym.make(ENV_ID, scenario=LAYOUT)))


def run_episode(env: gym.Env | None = None) -> dict[str, dict[str, int]]:
    """``STEPS`` filtered env steps plus a few random-point scans through LocalPerception."""
    env = make_env() if env is None else env
    env.reset(seed=0)
    for _ in range(STEPS):
        env.step(ACTION)
    perception, rng = LocalPerception(), np.random.default_rng(0)
    for k in range(3):
        ranges = rng.uniform(0.12, 3.5, 360)
        perception.update(LaserScan(0.0, 2 * np.pi / 360, 0.12, 3.5, ranges), np.zeros(3), 0.1 * k)
    return kernel_stats()


def in_subproc_vec_env(start_method: str) -> list[dict[str, Any]]:
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = SubprocVecEnv([make_env, make_env], start_method=start_method)
    try:
        venv.reset()
        for _ in range(STEPS):
            venv.step(np.repeat(ACTION[None], 2, axis=0))
        return venv.env_method("kernel_stats")
    finally:
        venv.close()


def in_ray() -> list[dict[str, Any]]:
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        task = ray.remote(num_cpus=1)(run_episode)
        return ray.get([task.remote(), task.remote()])
    finally:
        ray.shutdown()


def main(mode: str) -> None:
    if mode == "episode":
        result: Any = run_episode()
    elif mode in ("fork", "forkserver"):
        result = in_subproc_vec_env(mode)
    elif mode == "ray":
        result = in_ray()
    else:
        raise ValueError(f"mode must be episode, fork, forkserver or ray, got {mode!r}")
    print(json.dumps(result))


if __name__ == "__main__":  # guard: forkserver and Ray workers may import this module
    main(sys.argv[1])
