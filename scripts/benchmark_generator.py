"""Median time of the random scenario generator (runs inside every ``reset``).

Measures ``generate_scenario`` for 20 static + 5 moving obstacles in a 10 m x 10 m arena
(target: well under 10 ms, the env's whole reset must stay <= 20 ms), and its parts
measured on the same generated scenarios: the ``Scenario`` validation (pymunk overlap and
clearance checks; target < 2 ms for 25 obstacles) and the free-space grid (rasterize +
scipy label). Also a baseline from the same run: validating a 25-obstacle scenario by
testing every pair with ``shapes_overlap``, the naive way the validator avoids.

Usage: ``python scripts/benchmark_generator.py [--runs 300] [--seed 0]``
"""

from __future__ import annotations

import argparse
import itertools
import time

import numpy as np
import pymunk

from zcbf_gym.envs.free_space import FreeSpaceGrid
from zcbf_gym.envs.generator import GeneratorConfig, generate_scenario
from zcbf_gym.envs.geometry import shapes_overlap, swept_shapes
from zcbf_gym.envs.scenario import Scenario


def median_ms(fn, runs: int) -> float:
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))


def all_pairs(scenario: Scenario) -> bool:
    body = pymunk.Body(body_type=pymunk.Body.STATIC)
    shapes = [swept_shapes(o, body) for o in scenario.obstacles]
    return any(shapes_overlap(a, b) for a, b in itertools.combinations(shapes, 2))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    config = GeneratorConfig(arena_size=(10.0, 10.0), n_static=20, n_dynamic=5)
    rng = np.random.default_rng(args.seed)
    generate_scenario(config, rng)  # warm-up (imports, caches)
    generate = median_ms(lambda: generate_scenario(config, rng), args.runs)

    samples = [generate_scenario(config, np.random.default_rng(args.seed + k)) for k in range(20)]
    per = max(1, args.runs // len(samples))

    def rebuild(s: Scenario) -> Scenario:
        return Scenario(s.arena, s.obstacles, s.start, s.goals)

    validate = np.median([median_ms(lambda s=s: rebuild(s), per) for s in samples])
    grid = np.median([median_ms(lambda s=s: FreeSpaceGrid.of_scenario(s), per) for s in samples])
    naive = np.median([median_ms(lambda s=s: all_pairs(s), per) for s in samples])

    print("random scenario, 20 static + 5 moving obstacles, 10 m x 10 m arena")
    print(f"  generate_scenario (median of {args.runs}):  {generate:7.2f} ms  (target < 10 ms)")
    print(f"  Scenario validation (25 obstacles):       {validate:7.2f} ms  (target < 2 ms)")
    print(f"  baseline: all-pairs shapes_overlap only:  {naive:7.2f} ms")
    print(f"  ratio validation / all-pairs baseline:    {validate / naive:7.2f}")
    print(f"  FreeSpaceGrid.of_scenario (0.05 m cells): {grid:7.2f} ms")


if __name__ == "__main__":
    main()
