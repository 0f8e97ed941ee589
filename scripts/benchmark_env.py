"""Benchmark NavigationEnv.step: LiDAR backends, an optional baseline tree, compile time.

Every figure comes from a worker subprocess (this script with ``--worker``) pinned to one
core, run in interleaved rounds so that the machine's load hits all variants alike:

- the env of this tree with the numba ray cast (the default), the numpy reference and the
  per-beam pymunk ``segment_query_first`` LiDAR;
- with ``--baseline DIR``, the env of another source tree (e.g. a ``git archive`` of an
  older commit) with its default LiDAR: the "before" figure of the same run;
- ``np.add`` on two 8-float arrays in every worker, the yardstick for the machine's speed;
- with ``--effects``, the LDS-01 and Hokuyo UTM-30LX presets with every real-sensor effect
  on (range noise, mixed pixels, dropouts, scan skew, a mount; ``odometry="wheel"``) and
  the same beam layouts with every effect off (the ideal sensor, exact odometry).

Each worker drives a random scenario with 20 obstacles (5 moving) and 360 beams with
random actions (episodes restart, untimed, when they end) and reports the median step
time. Then two more workers sharing a new, empty numba cache directory time the first
``reset + step`` after the import: in the first the kernels compile, in the second they
load from that cache; the difference is the compile time. Last, the median ``reset``
time (random scenario generation included), of the baseline tree too.

    python scripts/benchmark_env.py [--steps 3000] [--rounds 3] [--baseline /tmp/base]
        [--effects]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def pin_to_one_core() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})


def yardstick_us(repeats: int = 20000) -> float:
    """Median time of ``np.add`` on two 8-float arrays into a third [us]."""
    a, b, out = np.ones(8), np.ones(8), np.empty(8)
    samples = []
    for _ in range(repeats):
        start = time.perf_counter_ns()
        np.add(a, b, out=out)
        samples.append(time.perf_counter_ns() - start)
    return statistics.median(samples) / 1000.0


EFFECTS_OFF = {
    "noise_std": 0.0,
    "noise_per_metre": 0.0,
    "dropout_prob": 0.0,
    "mixed_pixel_prob": 0.0,
    "time_increment": 0.0,
}


def make_env(backend: str | None, n_static: int, n_dynamic: int):
    """``backend``: a LiDAR backend, or ``"real:<preset>"`` / ``"ideal:<preset>"``."""
    from zcbf_gym.envs.navigation import NavigationEnv

    odometry = None
    if backend is not None and ":" in backend:
        effects, preset = backend.split(":")
        if effects == "real":
            lidar = {"preset": preset, "mount": (0.05, 0.0, 0.0)}
            odometry = "wheel"
        else:
            lidar = {"preset": preset, **EFFECTS_OFF}
    elif backend is None:
        lidar = {"num_beams": 360}
    else:
        lidar = {"num_beams": 360, "backend": backend}
    extra = {} if odometry is None else {"odometry": odometry}
    return NavigationEnv(
        scenario="random", n_static=n_static, n_dynamic=n_dynamic, lidar=lidar, **extra
    )


def step_times(env, steps: int, seed: int) -> list[float]:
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


def worker(args: argparse.Namespace) -> dict[str, float]:
    pin_to_one_core()
    backend = None if args.backend == "default" else args.backend
    if args.mode == "first-step":
        start = time.perf_counter()
        import zcbf_gym.envs.navigation  # noqa: F401

        imported = time.perf_counter()
        env = make_env(backend, args.static, args.dynamic)
        env.reset(seed=0)
        env.step(np.zeros(2, dtype=np.float32))
        return {"import": imported - start, "seconds": time.perf_counter() - imported}
    env = make_env(backend, args.static, args.dynamic)
    if args.mode == "reset":
        env.reset(seed=2)
        samples = []
        for _ in range(args.resets):
            start = time.perf_counter()
            env.reset()
            samples.append(time.perf_counter() - start)
        return {"median_ms": statistics.median(samples) * 1e3}
    step_times(env, 300, seed=1)  # warm-up (and compilation, if any)
    median = statistics.median(step_times(env, args.steps, seed=args.seed))
    return {"median_us": median * 1e6, "yardstick_us": yardstick_us()}


def run_worker(tree: Path, backend: str, mode: str, args, env_extra=None) -> dict[str, float]:
    command = [sys.executable, str(Path(__file__).resolve()), "--worker", "--mode", mode]
    command += ["--backend", backend, "--steps", str(args.steps), "--seed", str(args.seed)]
    command += ["--static", str(args.static), "--dynamic", str(args.dynamic)]
    command += ["--resets", str(args.resets)]
    environment = {**os.environ, "PYTHONPATH": str(tree), **(env_extra or {})}
    output = subprocess.run(command, env=environment, capture_output=True, text=True, check=True)
    return json.loads(output.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--static", type=int, default=15)
    parser.add_argument("--dynamic", type=int, default=5)
    parser.add_argument("--resets", type=int, default=100)
    parser.add_argument("--baseline", type=Path, help="another source tree to time alike")
    parser.add_argument(
        "--effects", action="store_true", help="also time real-sensor presets, effects on/off"
    )
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--mode", default="steps", help=argparse.SUPPRESS)
    parser.add_argument("--backend", default="default", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        print(json.dumps(worker(args)))
        return

    variants = [(REPO, "numba"), (REPO, "numpy"), (REPO, "pymunk")]
    if args.baseline is not None:
        variants.insert(0, (args.baseline.resolve(), "default"))
    if args.effects:
        for preset in ("lds-01", "hokuyo-utm-30lx"):
            variants += [(REPO, f"ideal:{preset}"), (REPO, f"real:{preset}")]
    print(
        f"NavigationEnv.step, random scenario, {args.static} static + {args.dynamic} moving "
        f"obstacles, 360 beams (or the preset's), {args.steps} random-action steps x "
        f"{args.rounds} rounds"
    )
    results: dict[tuple[Path, str], list[dict[str, float]]] = {v: [] for v in variants}
    for _ in range(args.rounds):
        for variant in variants:
            results[variant].append(run_worker(*variant, "steps", args))
    for (tree, backend), rounds in results.items():
        median = statistics.median(r["median_us"] for r in rounds)
        stick = statistics.median(r["yardstick_us"] for r in rounds)
        name = f"baseline {tree}" if tree != REPO else f"this tree, LiDAR {backend}"
        print(
            f"  {name:46s} median {median:8.1f} us ({1e6 / median:7.0f} steps/s); "
            f"np.add(8) {stick:.3f} us; rounds: "
            + ", ".join(f"{r['median_us']:.1f}" for r in rounds)
        )
    with tempfile.TemporaryDirectory() as cache:
        fresh = {"NUMBA_CACHE_DIR": cache}
        compiled = run_worker(REPO, "numba", "first-step", args, fresh)
        cached = run_worker(REPO, "numba", "first-step", args, fresh)
    print(
        f"  first reset + step of a new process: {compiled['seconds']:.2f} s with an empty "
        f"numba cache, {cached['seconds']:.2f} s with it filled: compile time "
        f"{compiled['seconds'] - cached['seconds']:.2f} s (import {cached['import']:.2f} s)"
    )
    trees = [(REPO, "numba")] + [(tree, b) for tree, b in variants if tree != REPO]
    for tree, backend in trees:
        resets = run_worker(tree, backend, "reset", args)["median_ms"]
        name = "this tree" if tree == REPO else f"baseline {tree}"
        print(f"  reset (random scenario generated), {name}: median {resets:.2f} ms")


if __name__ == "__main__":
    main()
