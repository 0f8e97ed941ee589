"""Benchmark PPO training throughput with and without the safety filter, in one run.

Trains PPO for a short while (default 2,048 env steps, 2 subprocess envs, four rollouts
of 256 steps per env) once per filter setting and prints, per setting, the median over
rollouts of the rollout-collection throughput (env steps/s of policy inference + env +
filter, what the filter slows down) and the overall training throughput (steps/s
including PPO's gradient updates, as SB3's ``time/fps``), then both as ratios of the
unfiltered baseline measured in the same run. With ``--repeats`` > 1 the figures are
medians over the repeats, and the repeats are interleaved (none, cbf-zone, none, ...) so
that a change of machine load hits every setting alike; each repeat's own collection ratio
is printed too (its spread shows how much the load moved the medians). The perception runs
on its default backend (``PerceptionConfig.backend``, numba). The yardstick (one ``np.add``
on 8 floats) is printed beside the figures.

    python scripts/benchmark_training.py [--steps 2048] [--n-envs 2] [--filters none cbf-zone]
        [--plugin MODULE]
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile

from bench_common import add8_yardstick

from zcbf_gym.control.methods import filter_method_names
from zcbf_gym.plugins import load_plugins
from zcbf_gym.training import TrainConfig, train


def measure(method: str, steps: int, n_envs: int, seed: int) -> tuple[float, float]:
    """(median collection steps/s, overall steps/s) of one short training run."""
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
    with tempfile.TemporaryDirectory() as out:
        result = train(config, out)
    throughput = result.summary["throughput"]
    return throughput["median_collection_steps_per_s"], throughput["steps_per_s"]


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
    runs: dict[str, list[tuple[float, float]]] = {method: [] for method in args.filters}
    for _ in range(args.repeats):
        for method in args.filters:
            runs[method].append(measure(method, args.steps, args.n_envs, args.seed))
    figures = {
        method: (statistics.median(r[0] for r in rs), statistics.median(r[1] for r in rs))
        for method, rs in runs.items()
    }
    baseline = figures.get("none", figures[args.filters[0]])
    print(f"{args.steps} steps, {args.n_envs} envs, {args.repeats} repeat(s), interleaved")
    print(f"yardstick np.add on 8 floats: {1e6 * add8_yardstick():.2f} us")
    print(
        f"{'filter':<10} {'collect/s':>10} {'train/s':>9} {'collect ratio':>14} {'train ratio':>12}"
    )
    for method, (collect, overall) in figures.items():
        print(
            f"{method:<10} {collect:>10.1f} {overall:>9.1f} "
            f"{collect / baseline[0]:>14.3f} {overall / baseline[1]:>12.3f}"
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
