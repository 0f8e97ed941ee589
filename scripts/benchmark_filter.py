"""Per-step cost of the safety filter: perception + filter, by method and obstacle count.

A TurtleBot3 Burger drives back and forth on a 1 m segment at the centre of a field of
``n`` static discs, every disc within 3.4 m of every pose (all ``n`` in LiDAR range; some
are occluded by others: the table shows how many tracks perception actually holds). Each
step makes an analytic 360-beam scan, runs the real perception and the filter on a nominal
input that drives straight ahead, so the discs beside the path enter their buffer zones and
the QP works. The poses are scripted, not the filter's output, so every method sees the
same scans. For ``cbf-zone``, ``cbf-all`` and ``mpc-all`` and each perception backend
(numba and numpy, measured in the same run) it prints the median whole step (perception +
filter), the median perception time, the filter's own median (step minus perception), the
median process CPU time of a step (it leaves out the time spent waiting for a core on a
loaded machine) and the ratio of each method's whole step to ``cbf-zone``'s, then
numpy/numba per method; then ``t(50) / t(1)`` for ``cbf-zone`` per backend; then the backup
MPC's median solve time (horizon 20, 5 obstacles, in the filter's stuck situation), with
the compiled NLP functions (:mod:`zcbf_gym.control.mpc_compile`, built first if the cache
lacks them) and interpreted, alternating, and the nominal MPC's.

A last section ("worst case") runs the real env instead: cluttered random worlds
(12 x 12 m, 25 static + 4 moving obstacles, 1 cm range noise) with two nominal policies,
the built-in :class:`~zcbf_gym.policies.MPCPolicy` and an adversarial one that
drives at the nearest LiDAR return, through ``SafetyFilterWrapper(env, method=m)`` for every
registered filter method (``--plugin MODULE`` adds a module's) and backend. Per row it
prints the median, p95, p99 and max of a wrapped step (filter + env step; the policy is not
timed), the median CPU time of one, the number and median wall (and CPU) time of the steps
in backup mode, and the median step of the bare env replaying the same (filtered) actions from the
same seeds right after, with the ratio wrapped/bare (of the wall-clock and of the CPU
medians). An episode that ends early is followed by a new one
(new seed) until the step count is reached.

    python scripts/benchmark_filter.py [--steps 300] [--obstacles 1 5 10 20 50]
        [--worst-steps 100] [--worst-seeds 1] [--sections disc mpc worst]
        [--backends numba numpy] [--plugin MODULE]

Every section prints the yardstick (one ``np.add`` on 8 floats, same run). The process
pins itself to one core (Linux).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import time
from collections.abc import Iterator
from dataclasses import replace

import gymnasium as gym
import numpy as np
from bench_common import add8_yardstick, format_jit_totals, jit_totals, percentiles_ms

import zcbf_gym  # noqa: F401  (registers the env)
from zcbf_gym.common import ROBOT_PRESETS, LaserScan
from zcbf_gym.control import FilterConfig, SafetyFilter, mpc_compile
from zcbf_gym.control.methods import filter_method_names
from zcbf_gym.control.mpc import MPCConfig, NominalMPC, SafeMPC
from zcbf_gym.perception import PerceptionConfig
from zcbf_gym.plugins import load_plugins
from zcbf_gym.policies import MPCPolicy
from zcbf_gym.wrappers import SafetyFilterWrapper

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


def run(
    method: str, discs: np.ndarray, steps: int, backends: list[str]
) -> dict[str, dict[str, float]]:
    """Per backend: median step, perception, filter-own and step CPU time [ms], track count.

    One filter per backend, stepped alternately on the same scans, so that a change of
    machine load hits every backend alike.
    """
    filters = {
        backend: SafetyFilter(
            ROBOT,
            FilterConfig(
                mpc_max_obstacles=max(8, len(discs) + 8),
                perception=PerceptionConfig(backend=backend),
            ),
            method,
        )
        for backend in backends
    }
    goal = np.array([4.0, 0.0])
    records: dict[str, list[tuple[float, ...]]] = {backend: [] for backend in backends}
    for k in range(steps):
        pose = scripted_pose(k)
        scan = scan_of(discs, pose)
        for backend, safety in filters.items():
            cpu = time.process_time()
            _, diag = safety.filter(U_NOMINAL, scan, pose, k * DT, goal=goal)
            cpu = time.process_time() - cpu
            perception = diag.perception.diagnostics["time_total"]
            records[backend].append((diag.total_time, perception, diag.n_tracks, cpu))
    results = {}
    for backend, rows in records.items():
        step, perception, tracks, cpu = np.array(rows[10:]).T  # the first scans: tracks
        results[backend] = {"step": 1e3 * np.median(step),
                            "perception": 1e3 * np.median(perception),
                            "own": 1e3 * np.median(step - perception),
                            "cpu": 1e3 * np.median(cpu),
                            "tracks": float(np.median(tracks))}  # fmt: skip
    return results


@contextlib.contextmanager
def interpreted_mpc() -> Iterator[None]:
    """MPCs built inside evaluate the NLP in CasADi's virtual machine (no compiled cache)."""
    previous = os.environ.get(mpc_compile.CACHE_VARIABLE)
    os.environ[mpc_compile.CACHE_VARIABLE] = "off"
    try:
        yield
    finally:
        if previous is None:
            del os.environ[mpc_compile.CACHE_VARIABLE]
        else:
            os.environ[mpc_compile.CACHE_VARIABLE] = previous


def build_compiled_backup(max_obstacles: int | None = None) -> tuple[bool, float]:
    """Build (or load) the compiled NLP functions of the filter's default backup MPC:
    ``(whether a solver now evaluates them, the time it took [s])``. ``mpc_max_obstacles``
    slots unless ``max_obstacles``."""
    config = FilterConfig()
    slots = config.mpc_max_obstacles if max_obstacles is None else max_obstacles
    start = time.perf_counter()
    backup = SafeMPC(ROBOT, replace(config.mpc, jit=True), slots, config.distance_model)
    return backup.compiled, time.perf_counter() - start


def mpc_solve_times(steps: int) -> tuple[float, float, float]:
    """Median warm solve [ms] of the backup SafeMPC (5 obstacles) evaluating the compiled
    NLP functions, of the same evaluating them interpreted (the two alternating on the same
    poses), and of NominalMPC."""
    config = FilterConfig().mpc  # the backup exactly as the filter builds it
    backup, nominal = SafeMPC(ROBOT, config, max_obstacles=5), NominalMPC(ROBOT, MPCConfig())
    with interpreted_mpc():
        interpreted = SafeMPC(ROBOT, config, max_obstacles=5)
    ellipses = np.array([[0.9, 0.05, 0.2, 0.1, 0.3], [1.6, -0.45, 0.15, 0.1, 1.0],
                         [2.3, 0.4, 0.25, 0.12, -0.4], [1.2, 0.9, 0.2, 0.15, 0.0],
                         [2.0, -1.2, 0.18, 0.1, 0.8]])  # fmt: skip
    obstacles = np.repeat(ellipses[:, None, :], config.horizon + 1, axis=1)
    goal, clearance = np.array([4.0, 0.0]), ROBOT.radius + 0.05
    times_backup, times_interpreted, times_nominal = [], [], []
    for k in range(steps):
        pose = scripted_pose(k) - np.array([0.6, 0.0, 0.0])  # the obstacles stay ahead
        for solver, times in ((backup, times_backup), (interpreted, times_interpreted)):
            start = time.perf_counter()
            solver.solve(pose, goal, U_NOMINAL, obstacles, clearance)
            times.append(time.perf_counter() - start)
        start = time.perf_counter()
        nominal.solve(pose, goal)
        times_nominal.append(time.perf_counter() - start)
    return (1e3 * np.median(times_backup[1:]), 1e3 * np.median(times_interpreted[1:]),
            1e3 * np.median(times_nominal[1:]))  # fmt: skip


WORST_CASE_ENV = dict(
    scenario="random", arena_size=(12.0, 12.0), n_static=25, n_dynamic=4,
    lidar={"noise_std": 0.01},
)  # fmt: skip


class NearestReturnPolicy:
    """Adversarial nominal policy: full speed, turning towards the nearest LiDAR return.

    It reads the env's scan directly (like the filter does), so it aims at whatever is
    closest, static or moving: the filter has to stop every approach.
    """

    def __init__(self, env: gym.Env) -> None:
        self.base = env.unwrapped

    def predict(self, observation: np.ndarray) -> tuple[np.ndarray, None]:
        scan, robot = self.base.scan, self.base.robot
        valid = scan.valid_mask()
        if not valid.any():
            return robot.input_to_action(np.array([robot.v_max, 0.0])).astype(np.float32), None
        ranges = np.where(valid, scan.ranges, np.inf)
        bearing = float(scan.angles[int(np.argmin(ranges))])
        bearing = (bearing + np.pi) % (2 * np.pi) - np.pi
        u = np.array([robot.v_max, np.clip(4.0 * bearing, -robot.w_max, robot.w_max)])
        return robot.input_to_action(u).astype(np.float32), None


def make_policy(name: str, env: gym.Env) -> MPCPolicy | NearestReturnPolicy:
    base = env.unwrapped
    if name == "mpc":
        return MPCPolicy(base.robot, base.observation_layout)
    return NearestReturnPolicy(env)


def wrapped_episodes(
    method: str, policy_name: str, seed: int, steps: int, backend: str
) -> tuple[list[float], list[float], list[str], list[np.ndarray], list[tuple[int, int]]]:
    """``steps`` wrapped steps (new episode on termination): wall and CPU times [s], modes,
    the actions the env executed, and ``(step index, seed)`` of every reset (the replay)."""
    config = FilterConfig(perception=PerceptionConfig(backend=backend))
    env = SafetyFilterWrapper(gym.make("zcbf_gym/Navigation-v0", **WORST_CASE_ENV),
                              config=config, method=method)  # fmt: skip
    policy = make_policy(policy_name, env)
    times, cpu, modes, actions, resets = [], [], [], [], [(0, seed)]
    observation, _ = env.reset(seed=seed)
    for k in range(steps):
        action, _ = policy.predict(observation)
        start, cpu_start = time.perf_counter(), time.process_time()
        observation, _, terminated, truncated, info = env.step(action)
        times.append(time.perf_counter() - start)
        cpu.append(time.process_time() - cpu_start)
        modes.append(info["filter_mode"])
        actions.append(np.asarray(info["filter_action_safe"], dtype=np.float32))
        if terminated or truncated:
            next_seed = seed + 1000 * len(resets)
            resets.append((k + 1, next_seed))
            observation, _ = env.reset(seed=next_seed)
    env.close()
    return times, cpu, modes, actions, resets


def bare_replay(
    actions: list[np.ndarray], resets: list[tuple[int, int]]
) -> tuple[list[float], list[float]]:
    """Per-step wall and CPU times [s] of the bare env stepping ``actions``, same resets."""
    env = gym.make("zcbf_gym/Navigation-v0", **WORST_CASE_ENV)
    reset_at = dict(resets)
    times, cpu = [], []
    for k, action in enumerate(actions):
        if k in reset_at:
            env.reset(seed=reset_at[k])
        start, cpu_start = time.perf_counter(), time.process_time()
        env.step(action)
        times.append(time.perf_counter() - start)
        cpu.append(time.process_time() - cpu_start)
    env.close()
    return times, cpu


def bench_worst_case(steps: int, seeds: int, backends: list[str]) -> None:
    print(f"\n## worst case: 12 x 12 m random worlds, 25 static + 4 moving, noise 1 cm; "
          f"{steps} steps x {seeds} seed(s) x 2 policies per method and backend")  # fmt: skip
    print(f"yardstick np.add on 8 floats: {1e6 * add8_yardstick():.2f} us")
    # Compilation (numba kernels, CasADi solvers) happens once per process: not in the table;
    # the backup's compiled NLP functions once per machine (then loaded from the cache).
    compiled, build_time = build_compiled_backup()
    print(f"backup MPC's compiled NLP functions: {'in use' if compiled else 'NOT available'} "
          f"(built or loaded in {build_time:.2f} s)")  # fmt: skip
    # 40 steps: seed 0's nearest-return episode engages cbf-zone's backup at step 27, so the
    # warm-up also loads what only the backup path calls (per backend: numba or numpy).
    for backend in backends:
        for method, warm_steps in (("cbf-zone", 40), ("mpc-all", 5)):
            wrapped_episodes(method, "nearest-return", 0, warm_steps, backend)
    print(f"{'method':9s} {'backend':>7s} {'median':>8s} {'p95':>8s} {'p99':>8s} {'max':>8s} "
          f"{'cpu med':>8s} {'backup n':>8s} {'backup med':>10s} {'(cpu)':>6s} {'bare med':>8s} "
          f"{'bare cpu':>8s} {'wrap/bare':>9s} {'(cpu)':>6s}  [ms]")  # fmt: skip
    for method in filter_method_names():
        medians = {}
        for backend in backends:
            wrapped, wrapped_cpu, bare, bare_cpu, backup, backup_cpu = [], [], [], [], [], []
            for policy_name in ("mpc", "nearest-return"):
                for seed in range(seeds):
                    times, cpu, modes, actions, resets = wrapped_episodes(
                        method, policy_name, seed, steps, backend
                    )
                    wrapped += times
                    wrapped_cpu += cpu
                    backup += [t for t, m in zip(times, modes, strict=True) if m == "backup"]
                    backup_cpu += [t for t, m in zip(cpu, modes, strict=True) if m == "backup"]
                    replay = bare_replay(actions, resets)
                    bare += replay[0]
                    bare_cpu += replay[1]
            median, p95, p99, worst = percentiles_ms(wrapped)
            backup_ms, bare_ms = percentiles_ms(backup)[0], percentiles_ms(bare)[0]
            backup_cpu_ms = percentiles_ms(backup_cpu)[0]
            cpu_ms, bare_cpu_ms = percentiles_ms(wrapped_cpu)[0], percentiles_ms(bare_cpu)[0]
            medians[backend] = median, cpu_ms
            print(f"{method:9s} {backend:>7s} {median:8.3f} {p95:8.3f} {p99:8.3f} {worst:8.3f} "
                  f"{cpu_ms:8.3f} {len(backup):8d} {backup_ms:10.3f} {backup_cpu_ms:6.2f} "
                  f"{bare_ms:8.3f} "
                  f"{bare_cpu_ms:8.3f} {median / bare_ms:9.2f} "
                  f"{cpu_ms / bare_cpu_ms:6.1f}")  # fmt: skip
        if {"numba", "numpy"} <= medians.keys():
            (wall_numba, cpu_numba), (wall_numpy, cpu_numpy) = medians["numba"], medians["numpy"]
            print(f"{method:9s} numpy/numba median step {wall_numpy / wall_numba:.2f} "
                  f"(cpu {cpu_numpy / cpu_numba:.2f})")  # fmt: skip


def bench_discs(obstacles: list[int], steps: int, seed: int, backends: list[str]) -> None:
    print(f"## disc fields, scripted poses, {steps} steps, backends {' and '.join(backends)} "
          "(stepped alternately)")  # fmt: skip
    print(f"yardstick np.add on 8 floats: {1e6 * add8_yardstick():.2f} us")
    print(f"{'method':9s} {'backend':>7s} {'obs':>4s} {'tracks':>6s} {'step ms':>8s} "
          f"{'percep ms':>9s} {'filter ms':>9s} {'cpu ms':>8s} {'x cbf-zone':>10s}")  # fmt: skip
    zone_steps: dict[str, dict[int, float]] = {backend: {} for backend in backends}
    for n in obstacles:
        discs = disc_field(n, seed + n)
        results = {
            (method, backend): figures
            for method in METHODS
            for backend, figures in run(method, discs, steps, backends).items()
        }
        for backend in backends:
            zone_steps[backend][n] = results["cbf-zone", backend]["step"]
        for (method, backend), r in results.items():
            ratio = r["step"] / results["cbf-zone", backend]["step"]
            print(f"{method:9s} {backend:>7s} {n:4d} {r['tracks']:6.0f} {r['step']:8.3f} "
                  f"{r['perception']:9.3f} {r['own']:9.3f} {r['cpu']:8.3f} "
                  f"{ratio:10.2f}")  # fmt: skip
        if {"numba", "numpy"} <= set(backends):
            ratios = ", ".join(
                f"{m} {results[m, 'numpy']['step'] / results[m, 'numba']['step']:.2f} "
                f"(cpu {results[m, 'numpy']['cpu'] / results[m, 'numba']['cpu']:.2f})"
                for m in METHODS
            )
            print(f"{'':9s} numpy/numba step, {n} obstacles: {ratios}")
    for backend, steps_by_n in zone_steps.items():
        if 1 in steps_by_n and 50 in steps_by_n:
            print(f"cbf-zone t(50) / t(1), {backend}: {steps_by_n[50] / steps_by_n[1]:.2f}")


def bench_mpc(steps: int) -> None:
    print("\n## MPC solves")
    print(f"yardstick np.add on 8 floats: {1e6 * add8_yardstick():.2f} us")
    compiled, build_time = build_compiled_backup(max_obstacles=5)
    print(f"compiled NLP functions at 5 slots: {'in use' if compiled else 'NOT available'} "
          f"(built or loaded in {build_time:.2f} s)")  # fmt: skip
    backup_ms, interpreted_ms, nominal_ms = mpc_solve_times(steps)
    print(f"backup SafeMPC (horizon 20, 5 obstacles): median solve {backup_ms:.2f} ms "
          f"(compiled: {compiled}); interpreted {interpreted_ms:.2f} ms "
          f"(interpreted / compiled {interpreted_ms / backup_ms:.2f}, alternating)")  # fmt: skip
    print(f"nominal MPC (horizon 20, no obstacles):    median solve {nominal_ms:.2f} ms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--obstacles", type=int, nargs="+", default=[1, 5, 10, 20, 50])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--worst-steps", type=int, default=100, help="steps per episode run")
    parser.add_argument("--worst-seeds", type=int, default=1, help="seeds per policy")
    parser.add_argument("--backends", nargs="+", choices=("numba", "numpy"),
                        default=["numba", "numpy"], help="perception backends")  # fmt: skip
    parser.add_argument("--sections", nargs="+", choices=("disc", "mpc", "worst"),
                        default=["disc", "mpc", "worst"])  # fmt: skip
    parser.add_argument("--plugin", action="append", default=[], metavar="MODULE",
                        help="import a module that registers filter methods first")  # fmt: skip
    args = parser.parse_args()
    load_plugins(args.plugin)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    if "disc" in args.sections:
        bench_discs(args.obstacles, args.steps, args.seed, args.backends)
    if "mpc" in args.sections:
        bench_mpc(args.steps // 2)
    if "worst" in args.sections:
        bench_worst_case(args.worst_steps, args.worst_seeds, args.backends)
    print(f"\nthis process: {format_jit_totals(jit_totals())}")


if __name__ == "__main__":
    main()
