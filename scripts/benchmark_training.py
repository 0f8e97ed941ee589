"""Benchmark PPO training throughput with and without the safety filter, in one run.

Trains PPO for a short while (default 2,048 env steps, 2 subprocess envs, four rollouts
of 256 steps per env) once per filter setting and prints, per setting, the median over
rollouts of the rollout-collection throughput (env steps/s of policy inference + env +
filter, what the filter slows down) and the overall training throughput (steps/s
including PPO's gradient updates, as SB3's ``time/fps``), then both as ratios of the
unfiltered baseline measured in the same run. With ``--repeats`` > 1 the figures are
medians over the repeats, and the repeats are interleaved (none, cbf-zone, none, ...) so
that a change of machine load hits every setting alike; each repeat's own collection ratio
is printed too (its spread shows how much the load moved the medians). Beside them: the
process CPU time per collected env step (median over rollouts) of this process (policy
inference, SB3) and of the env workers (``/proc``, Linux; 0 without subprocess envs, whose
work is then in this process), and the ratio of the unfiltered run's total to each
setting's (what the steps/s ratio would be if the CPU work were all that counted: it leaves
out waiting for a core, and the overlap of the workers). The perception runs
on its default backend (``PerceptionConfig.backend``, numba). The yardstick (one ``np.add``
on 8 floats) is printed beside the figures.

    python scripts/benchmark_training.py [--steps 2048] [--n-envs 2] [--filters none cbf-zone]
        [--plugin MODULE]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import tempfile

from bench_common import add8_yardstick
from stable_baselines3.common.callbacks import BaseCallback

from zcbf_gym.control.methods import filter_method_names
from zcbf_gym.plugins import load_plugins
from zcbf_gym.training import TrainConfig, train


class CollectionCPU(BaseCallback):
    """Process CPU time per env step of each rollout's collection: this process (policy
    inference, SB3) and the env workers together (their ``/proc/<pid>/stat``, Linux; clock
    ticks of 10 ms, so a rollout of 256 steps per env is good to a few percent).

    Unlike the steps/s it leaves out the time spent waiting for a core on a loaded machine.
    """

    def __init__(self) -> None:
        super().__init__()
        self.main: list[float] = []  # [s] per env step, one entry per rollout
        self.workers: list[float] = []
        self._start = (0.0, 0.0)

    def _pids(self) -> list[int]:
        return [process.pid for process in getattr(self.training_env, "processes", [])]

    def _now(self) -> tuple[float, float]:
        times = os.times()
        ticks = 0
        for pid in self._pids():
            with open(f"/proc/{pid}/stat") as stat:
                fields = stat.read().rsplit(")", 1)[1].split()
            ticks += int(fields[11]) + int(fields[12])  # utime, stime
        return times.user + times.system, ticks / os.sysconf("SC_CLK_TCK")

    def _on_rollout_start(self) -> None:
        self._start = self._now()

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        main, workers = self._now()
        steps = self.model.n_steps * self.training_env.num_envs
        self.main.append((main - self._start[0]) / steps)
        self.workers.append((workers - self._start[1]) / steps)


def measure(method: str, steps: int, n_envs: int, seed: int) -> tuple[float, ...]:
    """(median collection steps/s, overall steps/s, median CPU [s] per collected env step
    of this process and of the env workers) of one short training run."""
    n_steps = max(1, steps // (4 * n_envs))  # four rollouts
    rollout = n_steps * n_envs
    config = TrainConfig(
        filter_method=method,
        total_timesteps=steps,
        n_envs=n_envs,
        n_steps=n_steps,
        batch_size=max(2, math.gcd(64, rollout)) if rollout >= 2 else 2,
        seed=seed,
        checkpoint_freq=0,
        tensorboard=False,
        progress_bar=False,
    )
    cpu = CollectionCPU()
    with tempfile.TemporaryDirectory() as out:
        result = train(config, out, callbacks=[cpu])
    throughput = result.summary["throughput"]
    return (
        throughput["median_collection_steps_per_s"],
        throughput["steps_per_s"],
        statistics.median(cpu.main),
        statistics.median(cpu.workers),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2048, help="env steps per run")
    parser.add_argument("--n-envs", type=int, default=2, help="parallel envs")
    parser.add_argument("--repeats", type=int, default=1, help="runs per filter setting")
    parser.add_argument("--filters", nargs="+", default=["none", "cbf-zone"],
                        help="registered filter methods ('none': no filter)")  # fmt: skip
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--plugin", action="append", default=[], metavar="MODULE",
                        help="import a module that registers filter methods first")  # fmt: skip
    args = parser.parse_args()
    load_plugins(args.plugin)
    unknown = sorted(set(args.filters) - set(filter_method_names()))
    if unknown:
        parser.error(f"--filters: unknown {unknown}; known: {', '.join(filter_method_names())}")
    runs: dict[str, list[tuple[float, ...]]] = {method: [] for method in args.filters}
    for _ in range(args.repeats):
        for method in args.filters:
            runs[method].append(measure(method, args.steps, args.n_envs, args.seed))
    figures = {
        method: tuple(statistics.median(r[i] for r in rs) for i in range(4))
        for method, rs in runs.items()
    }
    baseline = figures.get("none", figures[args.filters[0]])
    print(f"{args.steps} steps, {args.n_envs} envs, {args.repeats} repeat(s), interleaved")
    print(f"yardstick np.add on 8 floats: {1e6 * add8_yardstick():.2f} us")
    print(
        f"{'filter':<10} {'collect/s':>10} {'train/s':>9} {'collect ratio':>14} {'train ratio':>12}"
        f" {'cpu main':>9} {'cpu envs':>9} {'cpu ratio':>10}  [cpu: ms per env step]"
    )
    for method, (collect, overall, main_cpu, env_cpu) in figures.items():
        cpu_ratio = (baseline[2] + baseline[3]) / (main_cpu + env_cpu)
        print(
            f"{method:<10} {collect:>10.1f} {overall:>9.1f} "
            f"{collect / baseline[0]:>14.3f} {overall / baseline[1]:>12.3f} "
            f"{1e3 * main_cpu:>9.3f} {1e3 * env_cpu:>9.3f} {cpu_ratio:>10.3f}"
        )
    if args.repeats > 1:
        # Each repeat's own ratio (its runs were neighbours in time): their spread shows
        # how far the machine's load moved the figures above.
        base_runs = runs.get("none", runs[args.filters[0]])
        for method, rs in runs.items():
            ratios = " ".join(f"{r[0] / b[0]:.3f}" for r, b in zip(rs, base_runs, strict=True))
            print(f"{method:<10} collect ratio per repeat: {ratios}")


if __name__ == "__main__":  # guard needed: SubprocVecEnv workers re-import the main module
    main()
