"""Median warm solve times of NominalMPC and SafeMPC (horizon 20), and the solvers side by side.

Closed loop: a TurtleBot3 Burger drives from (0, 0) toward (6.5, 0) through a fixed random field
of static ellipses (the first ones sit across the straight path, so the D-CBF rows bind), with
the exact unicycle step as the plant. Every configuration runs the same loop; the first call
(cold) is excluded. Wall time is the whole ``solve`` call; CPU time is this process only (less
sensitive to other load on a shared machine). Ratios are against the default solver with 5
obstacles, measured in the same run.

    python scripts/benchmark_mpc.py [--steps 60] [--jit]

``--jit`` adds FATROP with CasADi's JIT (C compiler; the build takes tens of seconds).
sqpmethod's qpOASES prints its banner once per process (it ignores ``printLevel`` there).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from zcbf_gym.common import ROBOT_PRESETS, unicycle_step
from zcbf_gym.control.mpc import MPCConfig, NominalMPC, SafeMPC

ROBOT = ROBOT_PRESETS["turtlebot3_burger"]
GOAL = np.array([6.5, 0.0])
CLEARANCE = ROBOT.radius + 0.05


def obstacle_field(count: int, horizon: int) -> np.ndarray:
    """``count`` static ellipses ``(count, horizon + 1, 5)``: path blockers first, then a field."""
    blockers = [(0.9, 0.05, 0.2, 0.1, 0.3), (1.6, -0.25, 0.15, 0.1, 1.0),
                (2.3, 0.2, 0.25, 0.12, -0.4), (3.1, -0.1, 0.2, 0.15, 0.0),
                (4.0, 0.3, 0.18, 0.1, 0.8)]  # fmt: skip
    rng = np.random.default_rng(7)
    ellipses = [np.array(b) for b in blockers]
    while len(ellipses) < count:
        centre = rng.uniform([0.5, -3.5], [6.0, 3.5])
        if abs(centre[1]) < 0.8:  # keep a corridor near the path for the extra obstacles
            continue
        if min(np.hypot(*(centre - e[:2])) for e in ellipses) < 0.7:
            continue
        a = rng.uniform(0.08, 0.25)
        ellipses.append(np.array([*centre, a, rng.uniform(0.05, a), rng.uniform(-1.5, 1.5)]))
    field = np.array(ellipses[:count])
    return np.repeat(field[:, None, :], horizon + 1, axis=1)


def run(solve, steps: int) -> dict[str, float]:
    pose = np.zeros(3)
    wall, cpu, iterations, failures = [], [], [], 0
    for step in range(steps):
        start = time.process_time()
        solution = solve(pose)
        elapsed = time.process_time() - start
        if step > 0:
            wall.append(solution.solve_time)
            cpu.append(elapsed)
            iterations.append(solution.iterations)
            failures += not solution.success
        pose = unicycle_step(pose, *solution.u, 0.1)
    return {
        "wall_ms": 1e3 * float(np.median(wall)),
        "cpu_ms": 1e3 * float(np.median(cpu)),
        "iterations": float(np.median(iterations)),
        "failures": failures,
        "x_final": float(pose[0]),
    }


def safe_case(config: MPCConfig, count: int, steps: int) -> dict[str, float]:
    start = time.perf_counter()
    mpc = SafeMPC(ROBOT, config, max_obstacles=count)
    build = time.perf_counter() - start
    obstacles = obstacle_field(count, config.horizon)
    result = run(lambda pose: mpc.solve(pose, GOAL, np.zeros(2), obstacles, CLEARANCE), steps)
    result["build_s"] = build
    return result


def report(label: str, result: dict[str, float], baseline: float | None) -> None:
    ratio = "" if baseline is None else f"  x{result['wall_ms'] / baseline:5.2f}"
    print(
        f"{label:34s} wall {result['wall_ms']:7.2f} ms  cpu {result['cpu_ms']:7.2f} ms  "
        f"iters {result['iterations']:4.0f}  failures {result['failures']:2d}  "
        f"build {result.get('build_s', 0.0):5.2f} s  x_end {result['x_final']:.2f}{ratio}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=60, help="closed-loop steps per case")
    parser.add_argument("--jit", action="store_true", help="also time FATROP with JIT")
    args = parser.parse_args()
    default = MPCConfig()
    print(f"horizon {default.horizon}, dt {default.dt} s, {args.steps} steps per case")

    baseline = safe_case(default, 5, args.steps)
    base_ms = baseline["wall_ms"]
    print(f"\n-- solvers, SafeMPC with 5 obstacles (ratio vs {default.solver}) --")
    report(f"{default.solver} (default)", baseline, base_ms)
    for solver in ("fatrop", "ipopt", "sqpmethod"):
        if solver != default.solver:
            report(solver, safe_case(MPCConfig(solver=solver), 5, args.steps), base_ms)
    if args.jit:
        report("fatrop + jit", safe_case(MPCConfig(solver="fatrop", jit=True), 5, args.steps),
               base_ms)  # fmt: skip

    print(f"\n-- {default.solver}, obstacles (ratio vs 5 obstacles) --")
    nominal = NominalMPC(ROBOT, default)
    report("NominalMPC (no obstacles)", run(lambda p: nominal.solve(p, GOAL), args.steps), base_ms)
    for count in (1, 5, 10, 20, 50):
        result = baseline if count == 5 else safe_case(default, count, args.steps)
        report(f"SafeMPC {count:2d} obstacles", result, base_ms)


if __name__ == "__main__":
    main()
