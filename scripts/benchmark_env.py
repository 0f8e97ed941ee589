"""Benchmark NavigationEnv: step and reset times, vectorized vs per-beam pymunk LiDAR.

Prints medians over several episodes of random actions in a random scenario with
20 obstacles (5 moving) and 360 beams, for the default vectorized ray cast and, in the
same run, for the LiDAR that calls pymunk's ``segment_query_first`` per beam; then the
median ``reset`` time, random scenario generation included.

    python scripts/benchmark_env.py [--steps 4000] [--static 15] [--dynamic 5]

The process pins itself to one core (Linux) so the figure is a one-core figure.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from zcbf_gym.envs.navigation import NavigationEnv


def make_env(backend: str, n_static: int, n_dynamic: int) -> NavigationEnv:
    return NavigationEnv(
        scenario="random",
        n_static=n_static,
        n_dynamic=n_dynamic,
        lidar={"num_beams": 360, "backend": backend},
    )


def step_times(env: NavigationEnv, steps: int, seed: int) -> list[float]:
    """Per-step wall times [s]; episodes restart (untimed) when they end."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, size=(steps, 2)).astype(np.float32)
    env.reset(seed=seed)
    times = []
    for action in actions:
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        times.append(time.perf_counter() - start)
        if terminated or truncated:
            env.reset()
    return times


def reset_times(env: NavigationEnv, count: int, seed: int) -> list[float]:
    env.reset(seed=seed)
    times = []
    for _ in range(count):
        start = time.perf_counter()
        env.reset()
        times.append(time.perf_counter() - start)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--static", type=int, default=15)
    parser.add_argument("--dynamic", type=int, default=5)
    parser.add_argument("--resets", type=int, default=200)
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

    print(
        f"NavigationEnv, random scenario with {args.static} static + {args.dynamic} moving "
        f"obstacles, 360 beams, {args.steps} random-action steps per backend"
    )
    medians = {}
    for backend in ("vectorized", "pymunk"):
        env = make_env(backend, args.static, args.dynamic)
        step_times(env, 200, seed=1)  # warm-up
        median = statistics.median(step_times(env, args.steps, seed=0))
        medians[backend] = median
        print(
            f"  step, {backend:10s} LiDAR: median {median * 1e6:7.1f} us"
            f" ({1 / median:8.0f} steps/s)"
        )
        env.close()
    print(
        f"  speed-up of the vectorized LiDAR env: {medians['pymunk'] / medians['vectorized']:.2f}x"
    )
    env = make_env("vectorized", args.static, args.dynamic)
    resets = reset_times(env, args.resets, seed=2)
    print(
        f"  reset (random scenario generated): median {statistics.median(resets) * 1e3:.2f} ms, "
        f"p90 {np.percentile(resets, 90) * 1e3:.2f} ms over {args.resets} resets"
    )


if __name__ == "__main__":
    main()
