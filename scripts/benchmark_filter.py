"""Per-step cost of the safety filter: perception + filter, by method and obstacle count.

A TurtleBot3 Burger drives back and forth on a 1 m segment at the centre of a field of
``n`` static discs, every disc within 3.4 m of every pose (all ``n`` in LiDAR range; some
are occluded by others: the table shows how many tracks perception actually holds). Each
step makes an analytic 360-beam scan, runs the real perception and the filter on a nominal
input that drives straight ahead, so the discs beside the path enter their buffer zones and
the QP works. The poses are scripted, not the filter's output, so every method sees the
same scans. For ``cbf-zone``, ``cbf-all`` and ``mpc-all`` (measured in the same run) it
prints the median whole step (perception + filter), the median perception time, the filter's
own median (step minus perception) and the ratio of each method's whole step to
``cbf-zone``'s; then ``t(50) / t(1)`` for ``cbf-zone``; then the backup MPC's median solve
time (horizon 20, 5 obstacles, in the filter's stuck situation) and the nominal MPC's.

    python scripts/benchmark_filter.py [--steps 300] [--obstacles 1 5 10 20 50]

The process pins itself to one core (Linux).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from zcbf_gym.common import ROBOT_PRESETS, LaserScan
from zcbf_gym.control import FilterConfig, SafetyFilter
from zcbf_gym.control.mpc import MPCConfig, NominalMPC, SafeMPC

ROBOT = ROBOT_PRESETS["turtlebot3_burger"]
DT = 0.1
ANGLES = np.arange(360) * 2 * np.pi / 360
METHODS = ("cbf-zone", "cbf-all", "mpc-all")
# The nominal input: straight ahead at full speed (the filter has to act near the discs).
U_NOMINAL = np.array([ROBOT.v_max, 0.0])


def disc_field(n: int, seed: int) -> np.ndarray:
    """``(n, 3)`` discs (x, y, radius): gaps >= 0.3 m, 0.5-3.3 m from the segment's centre."""
    rng = np.random.default_rng(seed)
    discs: list[np.ndarray] = []
    for _ in range(200_000):
        if len(discs) == n:
            return np.array(discs)
        distance, bearing = rng.uniform(0.5, 2.8), rng.uniform(-np.pi, np.pi)
        disc = np.array(
            [distance * np.cos(bearing), distance * np.sin(bearing), rng.uniform(0.06, 0.14)]
        )
        # Off the segment (the robot must fit) and apart from each other.
        if abs(disc[1]) < disc[2] + ROBOT.radius + 0.05 and abs(disc[0]) < 0.6 + disc[2]:
            continue
        if all(np.hypot(*(disc[:2] - d[:2])) > disc[2] + d[2] + 0.3 for d in discs):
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


def scripted_pose(k: int) -> np.ndarray:
    """Back and forth on x in [-0.5, 0.5] m (period 20 s), heading along +x."""
    return np.array([0.5 * np.sin(2 * np.pi * k * DT / 20.0), 0.0, 0.0])


def run(method: str, discs: np.ndarray, steps: int) -> dict[str, float]:
    config = FilterConfig(mpc_max_obstacles=max(8, len(discs) + 8))
    safety = SafetyFilter(ROBOT, config, method)
    goal = np.array([4.0, 0.0])
    step, perception, tracks = [], [], []
    for k in range(steps):
        pose = scripted_pose(k)
        _, diag = safety.filter(U_NOMINAL, scan_of(discs, pose), pose, k * DT, goal=goal)
        step.append(diag.total_time)
        perception.append(diag.perception.diagnostics["time_total"])
        tracks.append(diag.n_tracks)
    warm = slice(10, None)  # the first scans build the tracks
    step_ms = 1e3 * np.median(step[warm])
    perception_ms = 1e3 * np.median(perception[warm])
    own_ms = 1e3 * np.median(np.subtract(step, perception)[warm])
    return {"step": step_ms, "perception": perception_ms, "own": own_ms,
            "tracks": float(np.median(tracks[warm]))}  # fmt: skip


def mpc_solve_times(steps: int) -> tuple[float, float]:
    """Median warm solve [ms] of the backup SafeMPC (5 obstacles) and of NominalMPC."""
    config = FilterConfig().mpc  # the backup exactly as the filter builds it
    backup, nominal = SafeMPC(ROBOT, config, max_obstacles=5), NominalMPC(ROBOT, MPCConfig())
    ellipses = np.array([[0.9, 0.05, 0.2, 0.1, 0.3], [1.6, -0.45, 0.15, 0.1, 1.0],
                         [2.3, 0.4, 0.25, 0.12, -0.4], [1.2, 0.9, 0.2, 0.15, 0.0],
                         [2.0, -1.2, 0.18, 0.1, 0.8]])  # fmt: skip
    obstacles = np.repeat(ellipses[:, None, :], config.horizon + 1, axis=1)
    goal, clearance = np.array([4.0, 0.0]), ROBOT.radius + 0.05
    times_backup, times_nominal = [], []
    for k in range(steps):
        pose = scripted_pose(k) - np.array([0.6, 0.0, 0.0])  # the obstacles stay ahead
        start = time.perf_counter()
        backup.solve(pose, goal, U_NOMINAL, obstacles, clearance)
        times_backup.append(time.perf_counter() - start)
        start = time.perf_counter()
        nominal.solve(pose, goal)
        times_nominal.append(time.perf_counter() - start)
    return 1e3 * np.median(times_backup[1:]), 1e3 * np.median(times_nominal[1:])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--obstacles", type=int, nargs="+", default=[1, 5, 10, 20, 50])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    print(f"{'method':9s} {'obs':>4s} {'tracks':>6s} {'step ms':>8s} {'percep ms':>9s} "
          f"{'filter ms':>9s} {'x cbf-zone':>10s}")  # fmt: skip
    zone_steps = {}
    for n in args.obstacles:
        discs = disc_field(n, args.seed + n)
        results = {method: run(method, discs, args.steps) for method in METHODS}
        zone_steps[n] = results["cbf-zone"]["step"]
        for method, r in results.items():
            ratio = r["step"] / results["cbf-zone"]["step"]
            print(f"{method:9s} {n:4d} {r['tracks']:6.0f} {r['step']:8.3f} "
                  f"{r['perception']:9.3f} {r['own']:9.3f} {ratio:10.2f}")  # fmt: skip
    if 1 in zone_steps and 50 in zone_steps:
        print(f"cbf-zone t(50) / t(1) = {zone_steps[50] / zone_steps[1]:.2f}")
    backup_ms, nominal_ms = mpc_solve_times(args.steps // 2)
    print(f"backup SafeMPC (horizon 20, 5 obstacles): median solve {backup_ms:.2f} ms")
    print(f"nominal MPC (horizon 20, no obstacles):    median solve {nominal_ms:.2f} ms")


if __name__ == "__main__":
    main()
