"""Per-step cost of the safety filter variants (the paper's Table II, this package's layouts).

A TurtleBot3 Burger drives toward a goal through seeded random discs with a go-to-goal
nominal policy; each step runs the real perception on an analytic 360-beam scan and the
chosen filter. Prints the median and mean optimisation time (QP/MPC, ``solve_time``; the
paper reports means), the median whole step (perception included, ``total_time``), the ratio
of each method's mean solve time to ``cbf-zone``'s measured in the same run, and closed-loop
outcomes (smallest disc-to-body gap, time to the goal, nan = not reached). Then
micro-benchmarks the barrier models and one QP solve.

    python scripts/benchmark_filter.py --steps 600 --obstacles 1 5 10 20
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from zcbf_gym.common import ROBOT_PRESETS, LaserScan, unicycle_step
from zcbf_gym.control import FILTER_METHODS, FilterConfig, SafetyFilter, barrier
from zcbf_gym.control.safety_qp import SafetyQP

ROBOT = ROBOT_PRESETS["turtlebot3_burger"]
DT = 0.1
GOAL = np.array([8.0, 0.0])
# Every gap between discs exceeds the width the filter needs (2 (r + R_safe + L + c_k) = 0.61 m)
# so a layout has no closed pockets; the local filters are not planners.
MIN_GAP = 0.65
ANGLES = np.arange(360) * 2 * np.pi / 360


def make_discs(n: int, seed: int) -> np.ndarray:
    """``(n, 3)`` discs (x, y, radius) between start and goal, clear of both ends."""
    rng = np.random.default_rng(seed)
    discs: list[np.ndarray] = []
    for _ in range(100_000):
        if len(discs) == n:
            return np.array(discs).reshape(-1, 3)
        disc = np.array([rng.uniform(0.6, 7.4), rng.uniform(-2.5, 2.5), rng.uniform(0.1, 0.3)])
        ends_clear = all(np.hypot(*(disc[:2] - p)) > disc[2] + 0.4 for p in (np.zeros(2), GOAL))
        apart = all(np.hypot(*(disc[:2] - d[:2])) > disc[2] + d[2] + MIN_GAP for d in discs)
        if ends_clear and apart:
            discs.append(disc)
    raise RuntimeError(f"could not place {n} discs")


def scan_of(discs: np.ndarray, pose: np.ndarray) -> LaserScan:
    """Exact ray-disc intersections for every beam (nearest hit, inf for none)."""
    phi = ANGLES + pose[2]
    d = np.column_stack((np.cos(phi), np.sin(phi)))
    rel = discs[:, :2] - pose[:2]
    proj = d @ rel.T
    disc_term = proj**2 - (np.sum(rel**2, axis=1) - discs[:, 2] ** 2)
    hit = np.where(disc_term >= 0, proj - np.sqrt(np.maximum(disc_term, 0.0)), np.inf)
    hit = np.where(hit > 0, hit, np.inf).min(axis=1, initial=np.inf)
    return LaserScan(0.0, 2 * np.pi / 360, 0.12, 3.5, np.where(hit <= 3.5, hit, np.inf))


def go_to(pose: np.ndarray) -> np.ndarray:
    heading = np.arctan2(GOAL[1] - pose[1], GOAL[0] - pose[0]) - pose[2]
    heading = np.arctan2(np.sin(heading), np.cos(heading))
    return np.array([ROBOT.v_max * max(np.cos(heading), 0.0),
                     np.clip(3.0 * heading, -ROBOT.w_max, ROBOT.w_max)])  # fmt: skip


def run(method: str, discs: np.ndarray, steps: int) -> dict[str, float]:
    filt = SafetyFilter(ROBOT, FilterConfig(), method)
    pose = np.zeros(3)
    solve, total, clearance, reached_at = [], [], np.inf, np.nan
    for k in range(steps):
        u, diag = filt.filter(go_to(pose), scan_of(discs, pose), pose, k * DT, goal=GOAL)
        solve.append(diag.solve_time)
        total.append(diag.total_time)
        pose = unicycle_step(pose, u[0], u[1], DT)
        gaps = np.hypot(*(discs[:, :2] - pose[:2]).T) - discs[:, 2] - ROBOT.radius
        clearance = min(clearance, float(gaps.min(initial=np.inf)))
        if np.hypot(*(pose[:2] - GOAL)) < 0.15:
            reached_at = (k + 1) * DT
            break
    return {
        "solve_ms": 1e3 * float(np.median(solve)),
        "mean_ms": 1e3 * float(np.mean(solve)),
        "total_ms": 1e3 * float(np.median(total)),
        "clearance": clearance,
        "reached_s": reached_at,
    }


def micro_benchmarks(repeats: int = 2000) -> None:
    rng = np.random.default_rng(0)
    ellipses = np.column_stack((rng.uniform(-3, 3, (20, 2)), rng.uniform(0.2, 0.5, 20),
                                rng.uniform(0.05, 0.2, 20), rng.uniform(-3, 3, 20)))  # fmt: skip
    point = np.zeros(2)
    for model in ("radial", "exact"):
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            barrier(point, ellipses, 0.2, model)
            times.append(time.perf_counter() - start)
        print(f"barrier {model:6s} (20 ellipses, value + gradients): "
              f"{1e6 * np.median(times):7.1f} us")  # fmt: skip
    A, b = ROBOT.input_set
    qp = SafetyQP(A, b, 16)
    times = []
    for _ in range(repeats):
        lg = np.column_stack((rng.uniform(-1, -0.5, 3), rng.uniform(-0.05, 0.05, 3)))
        start = time.perf_counter()
        qp.solve(np.array([0.22, 0.0]), lg, rng.uniform(-0.1, 0.0, 3))
        times.append(time.perf_counter() - start)
    print(f"safety QP (3 active rows, 16 padded, OSQP):        {1e6 * np.median(times):7.1f} us")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--obstacles", type=int, nargs="+", default=[1, 5, 10, 20])
    parser.add_argument("--methods", nargs="+", default=list(FILTER_METHODS))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(f"{'method':9s} {'obs':>4s} {'solve ms':>9s} {'mean ms':>8s} {'x cbf-zone':>10s} "
          f"{'step ms':>8s} {'min gap m':>9s} {'goal s':>7s}")  # fmt: skip
    for n in args.obstacles:
        discs = make_discs(n, args.seed + n)
        results = {m: run(m, discs, args.steps) for m in args.methods}
        base = results.get("cbf-zone", {}).get("mean_ms", np.nan)
        for method, r in results.items():
            ratio = r["mean_ms"] / base if base and base > 0 else np.nan
            print(f"{method:9s} {n:4d} {r['solve_ms']:9.3f} {r['mean_ms']:8.3f} {ratio:10.2f} "
                  f"{r['total_ms']:8.3f} {r['clearance']:9.3f} {r['reached_s']:7.1f}")  # fmt: skip
    micro_benchmarks()


if __name__ == "__main__":
    main()
