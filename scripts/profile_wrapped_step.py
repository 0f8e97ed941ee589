"""Where a wrapped ``cbf-zone`` step goes: perception, control, env, the wrapper's own work.

Steps ``SafetyFilterWrapper(env, method="cbf-zone")`` and times, inside every step, the
filter call (``SafetyFilter.filter``), the perception's ``update`` and the control law
(``SafetyFilter._control``: barriers, zones, QP, backup MPC, diagnostics) in it, and the
env step below the wrapper; what is left is the filter's own input checks (filter minus
perception minus control) and the wrapper's own work (step minus filter minus env:
action mapping, sensor reads, info keys). Two worlds:

- ``worst``: ``benchmark_filter.py``'s worst case (12 x 12 m, 25 static + 4 moving
  obstacles, 1 cm noise) with its two nominal policies (MPC, nearest return) and seeds;
- ``training``: the PPO training env (:func:`~zcbf_gym.training.envs.make_training_env`)
  with PPO's initial exploration (actions drawn from N(0, 1), clipped to [-1, 1]).

Prints the median (and mean) of each part per step, over all steps and over the steps not
in backup mode, with the yardstick (one ``np.add`` on 8 floats). The timers add about a
microsecond per timed call.

    python scripts/profile_wrapped_step.py [--world worst|training] [--steps 150] [--seeds 2]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from bench_common import add8_yardstick
from benchmark_filter import WORST_CASE_ENV, make_policy

from zcbf_gym.training.envs import make_training_env
from zcbf_gym.wrappers import SafetyFilterWrapper

PARTS = ("step", "filter", "perception", "control", "env")


def timed(owner: Any, name: str, into: dict[str, float], key: str) -> None:
    """Replace ``owner.name`` by a version that adds its wall time [s] to ``into[key]``."""
    function: Callable[..., Any] = getattr(owner, name)

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            into[key] += time.perf_counter() - start

    setattr(owner, name, wrapper)


def episode_rows(world: str, policy_name: str, seed: int, steps: int) -> list[tuple]:
    """Per step: the times [s] of ``PARTS`` and the filter mode."""
    if world == "worst":
        env = SafetyFilterWrapper(gym.make("zcbf_gym/Navigation-v0", **WORST_CASE_ENV))
        policy = make_policy(policy_name, env)
        act = lambda observation: policy.predict(observation)[0]  # noqa: E731
    else:
        env = make_training_env("cbf-zone")
        rng = np.random.default_rng(seed)
        act = lambda observation: np.clip(rng.normal(size=2), -1, 1).astype(np.float32)  # noqa: E731
    part = dict.fromkeys(PARTS, 0.0)
    timed(env.safety_filter, "filter", part, "filter")
    timed(env.safety_filter.perception, "update", part, "perception")
    timed(env.safety_filter, "_control", part, "control")
    timed(env.env, "step", part, "env")
    rows = []
    observation, _ = env.reset(seed=seed)
    for _ in range(steps):
        action = act(observation)
        part.update(dict.fromkeys(PARTS, 0.0))
        start = time.perf_counter()
        observation, _, terminated, truncated, info = env.step(action)
        part["step"] = time.perf_counter() - start
        rows.append((*(part[p] for p in PARTS), info["filter_mode"]))
        if terminated or truncated:
            observation, _ = env.reset(seed=seed + 1000)
    env.close()
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", choices=("worst", "training"), default="worst")
    parser.add_argument("--steps", type=int, default=150, help="steps per episode run")
    parser.add_argument("--seeds", type=int, default=2, help="seeds per policy")
    args = parser.parse_args()
    policies = ("mpc", "nearest-return") if args.world == "worst" else ("gaussian",)
    episode_rows(args.world, policies[0], 0, 5)  # numba kernels and solvers load once
    rows = [
        row
        for policy_name in policies
        for seed in range(args.seeds)
        for row in episode_rows(args.world, policy_name, seed, args.steps)
    ]
    times = 1e3 * np.array([row[:5] for row in rows])
    no_backup = np.array([row[5] != "backup" for row in rows])
    step, filtered, perception, control, env = times.T
    parts = {
        "wrapped step": step,
        "filter call": filtered,
        "  perception": perception,
        "  control (barriers, zones, QP, MPC, diagnostics)": control,
        "  the filter's own input checks": filtered - perception - control,
        "env step below the wrapper": env,
        "the wrapper's own work": step - filtered - env,
    }
    print(f"world {args.world}: {len(rows)} steps, {np.sum(~no_backup)} in backup mode")
    print(f"yardstick np.add on 8 floats: {1e6 * add8_yardstick():.2f} us")
    print(f"{'part':52s} {'median':>8s} {'mean':>8s} {'median, no backup':>18s}  [ms]")
    for name, values in parts.items():
        print(
            f"{name:52s} {np.median(values):8.3f} {np.mean(values):8.3f} "
            f"{np.median(values[no_backup]):18.3f}"
        )


if __name__ == "__main__":
    main()
