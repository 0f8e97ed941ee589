"""Micro-benchmark of the simulator core: World.step and the three LiDAR implementations.

Builds a seeded 12 m x 8 m world with 20 obstacles (5 moving: Bounce, Waypoints, Orbit,
RandomWalk, Bounce) of all three shapes, drives the robot with a wandering input, and
prints per-call medians [us] of ``World.step``, ``Lidar.scan`` with the numba kernel (the
default) and with the numpy reference, ``PymunkLidar.scan`` (one pymunk query per beam),
their ratios, ``step + scan`` and the ``np.add`` yardstick, all measured in the same run.
The whole-env benchmark is ``scripts/benchmark_env.py`` (the env adds observation
encoding and reward on top).

Usage: PYTHONPATH=. python scripts/benchmark_lidar.py [--steps 3000] [--beams 360] [--seed 0]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from zcbf_gym.common import ROBOT_PRESETS
from zcbf_gym.envs.lidar import Lidar, LidarConfig, PymunkLidar
from zcbf_gym.envs.scenario import (
    Arena,
    Bounce,
    Box,
    Circle,
    Obstacle,
    Orbit,
    Polygon,
    RandomWalk,
    Scenario,
    Waypoints,
)
from zcbf_gym.envs.world import World

CELL = 2.0
COLUMNS, ROWS = 6, 4  # 24 cells: 20 obstacles, 4 free cells (start, goal and corridors)
MOVING = ("bounce", "waypoints", "orbit", "walk", "bounce")


def make_shape(rng: np.random.Generator, kind: int):
    if kind == 0:
        return Circle(float(rng.uniform(0.15, 0.4)))
    if kind == 1:
        return Box(float(rng.uniform(0.2, 0.7)), float(rng.uniform(0.2, 0.7)))
    angles = np.sort(rng.uniform(0.0, 2.0 * math.pi, 6))
    radius = float(rng.uniform(0.2, 0.4))
    return Polygon(tuple((radius * math.cos(a), radius * math.sin(a)) for a in angles))


def make_obstacle(rng: np.random.Generator, cell: tuple[int, int], index: int, motion: str):
    x0, y0 = cell[0] * CELL, cell[1] * CELL
    centre = np.array([x0 + 0.5 * CELL, y0 + 0.5 * CELL])
    shape = make_shape(rng, index % 3)
    angle = float(rng.uniform(-math.pi, math.pi))
    region = (x0 + 0.1, y0 + 0.1, x0 + CELL - 0.1, y0 + CELL - 0.1)
    position = tuple(float(v) for v in centre)
    if motion == "static":
        return Obstacle(shape, position, angle)
    if motion == "bounce":
        velocity = tuple(float(v) for v in rng.uniform(-0.3, 0.3, 2))
        return Obstacle(shape, position, angle, Bounce(velocity, region))
    if motion == "walk":
        return Obstacle(shape, position, angle, RandomWalk(0.25, region, 1.0))
    if motion == "waypoints":
        points = ((x0 + 0.5, y0 + 0.5), (x0 + 1.5, y0 + 1.5))
        return Obstacle(shape, (x0 + 0.5, y0 + 1.5), angle, Waypoints(points, 0.3))
    start = (float(centre[0] + 0.3), float(centre[1]))
    return Obstacle(shape, start, angle, Orbit(position, 0.6))


def benchmark_scenario(seed: int) -> Scenario:
    rng = np.random.default_rng(seed)
    cells = [(c, r) for r in range(ROWS) for c in range(COLUMNS)]
    free = {(0, 0), (COLUMNS - 1, ROWS - 1), (2, 1), (3, 2)}
    occupied = [c for c in cells if c not in free]
    moving_at = dict(
        zip(rng.choice(len(occupied), len(MOVING), replace=False).tolist(), MOVING, strict=True)
    )
    obstacles = tuple(
        make_obstacle(rng, cell, k, moving_at.get(k, "static")) for k, cell in enumerate(occupied)
    )
    arena = Arena(0.0, 0.0, COLUMNS * CELL, ROWS * CELL)
    goal = ((COLUMNS - 0.5) * CELL, (ROWS - 0.5) * CELL)
    return Scenario(arena, obstacles, (0.5 * CELL, 0.5 * CELL, 0.0), (goal,))


def median_us(samples: list[int]) -> float:
    return float(np.median(samples)) / 1000.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--beams", type=int, default=360)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    scenario = benchmark_scenario(args.seed)
    robot = ROBOT_PRESETS["turtlebot3_burger"]
    world = World(scenario, robot, np.random.default_rng(args.seed))
    config = LidarConfig(num_beams=args.beams)
    lidar, oracle = Lidar(config, world), PymunkLidar(config, world)
    reference = Lidar(LidarConfig(num_beams=args.beams, backend="numpy"), world)
    lidar.scan()  # compile (or load from the cache) before timing
    rng = np.random.default_rng(args.seed + 1)
    moving = sum(o.is_moving for o in scenario.obstacles)
    print(f"{len(scenario.obstacles)} obstacles ({moving} moving), {args.beams} beams")

    step_ns, scan_ns, numpy_ns, oracle_ns, both_ns, add_ns = [], [], [], [], [], []
    a, b, out = np.ones(8), np.ones(8), np.empty(8)
    worst = worst_numpy = 0.0
    for k in range(args.steps):
        u = np.array([robot.v_max * rng.uniform(0.3, 1.0), robot.w_max * math.sin(0.05 * k)])
        t0 = time.perf_counter_ns()
        collided = world.step(u)
        t1 = time.perf_counter_ns()
        scan = lidar.scan()
        t2 = time.perf_counter_ns()
        step_ns.append(t1 - t0)
        scan_ns.append(t2 - t1)
        both_ns.append(t2 - t0)
        t3 = time.perf_counter_ns()
        numpy_scan = reference.scan()
        t4 = time.perf_counter_ns()
        np.add(a, b, out=out)
        add_ns.append(time.perf_counter_ns() - t4)
        numpy_ns.append(t4 - t3)
        worst_numpy = max(worst_numpy, _max_difference(scan.ranges, numpy_scan.ranges))
        if k % 10 == 0:  # the oracle is slow: sample it
            t5 = time.perf_counter_ns()
            oracle.scan()
            oracle_ns.append(time.perf_counter_ns() - t5)
            worst = max(worst, _max_difference(scan.ranges, oracle.scan().ranges))
        if collided:
            world.teleport_robot(scenario.start)

    compiled, numpy_cast, per_beam = median_us(scan_ns), median_us(numpy_ns), median_us(oracle_ns)
    print(f"world.step           median {median_us(step_ns):8.1f} us")
    print(f"Lidar.scan           median {compiled:8.1f} us  (numba kernel, the default)")
    print(f"Lidar.scan           median {numpy_cast:8.1f} us  (numpy reference)")
    print(f"PymunkLidar.scan     median {per_beam:8.1f} us  (per-beam segment_query_first)")
    print(f"numba vs numpy       {numpy_cast / compiled:8.1f} x faster")
    print(f"numba vs pymunk      {per_beam / compiled:8.1f} x faster")
    print(f"world.step + scan    median {median_us(both_ns):8.1f} us  (numba scan)")
    print(f"np.add on 8 floats   median {median_us(add_ns):8.3f} us  (yardstick)")
    print(f"max |numba - pymunk| over sampled scans: {worst:.2e} m")
    print(f"max |numba - numpy| over all scans: {worst_numpy:.2e} m")


def _max_difference(ours: np.ndarray, reference: np.ndarray) -> float:
    finite = np.isfinite(reference)
    if not finite.any():
        return 0.0
    return float(np.abs(ours[finite] - reference[finite]).max())


if __name__ == "__main__":
    main()
