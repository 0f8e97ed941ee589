"""Methods x scenarios x seeds: run episodes in parallel, record them, resume where left off.

:func:`run_job` is a top-level, picklable function that builds its own env, safety layer and
policy for one :class:`~zcbf_gym.evaluation.episode_store.Job`, runs the episode and returns
a JSON-ready payload, so it runs the same in-process, in a spawned/forkserver worker process
or as a Ray task. :func:`run_jobs` runs the jobs not yet on disk on one of the
:data:`BACKENDS` and writes every payload as it arrives, then the index. Worker processes
and Ray tasks first import the plugins loaded here (:mod:`zcbf_gym.plugins`), so a method a
plugin registered runs there too. Every control
decision uses simulated time only, so payloads are identical whichever backend ran them,
except the wall-clock timing fields.

Jobs, keys and the episode/index files live in :mod:`episode_store`; the names defined there
are re-exported here, where callers have always imported them.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from zcbf_gym.common.validation import check_choice, check_int
from zcbf_gym.evaluation.episode_store import (
    INDEX_COLUMNS,
    RESULTS_VERSION,
    STEP_COLUMNS,
    TIMING_FIELDS,
    Job,
    episode_path,
    index_row,
    job_key,
    load_episode,
    strip_timings,
    write_episode,
    write_index,
)

__all__ = [
    "BACKENDS",
    "INDEX_COLUMNS",
    "RESULTS_VERSION",
    "SNAPSHOT_EVERY",
    "SNAPSHOT_PREDICTION_STEPS",
    "STEP_COLUMNS",
    "TIMING_FIELDS",
    "Job",
    "RunReport",
    "episode_path",
    "index_row",
    "job_key",
    "load_episode",
    "make_job_env",
    "run_job",
    "run_jobs",
    "strip_timings",
    "write_episode",
    "write_index",
]

logger = logging.getLogger(__name__)

#: Perception snapshots (tracked + predicted ellipses) every this many steps (figures).
SNAPSHOT_EVERY = 50
SNAPSHOT_PREDICTION_STEPS = 10
BACKENDS = ("serial", "process", "ray")


def _num_obstacles(job: Job) -> int:
    from zcbf_gym.envs.generator import resolve_scenario

    if job.generator:
        settings = dict(job.generator)
        return int(settings.get("n_static", 10)) + int(settings.get("n_dynamic", 2))
    return len(resolve_scenario(job.scenario).obstacles)


def make_job_env(job: Job) -> Any:
    """The job's env: ``gym.make`` with the time limit, wrapped by the method's safety layer."""
    import gymnasium as gym

    import zcbf_gym
    from zcbf_gym.evaluation.methods import DEFAULT_BARRIER, get_method

    gym.register_envs(zcbf_gym)
    if job.generator:
        env = gym.make("zcbf_gym/Navigation-v0", scenario="random",
                       max_episode_steps=job.max_steps, **dict(job.generator))  # fmt: skip
    else:
        env = gym.make("zcbf_gym/Navigation-v0", scenario=job.scenario,
                       max_episode_steps=job.max_steps)  # fmt: skip
    return get_method(job.method).wrap(env, _num_obstacles(job), job.barrier or DEFAULT_BARRIER)


class _SnapshotPolicy:
    """Wraps the nominal policy and, every ``SNAPSHOT_EVERY`` steps, keeps what the filter
    perceived at the previous step (tracked ellipses, dynamic flags, predictions)."""

    def __init__(self, policy: Any, env: Any) -> None:
        self.policy, self.env = policy, env
        self.snapshots: list[dict[str, Any]] = []
        self._steps = 0

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None) -> Any:
        if self._steps and self._steps % SNAPSHOT_EVERY == 0:
            self._snapshot()
        self._steps += 1
        return self.policy.predict(observation, state=state)

    def _snapshot(self) -> None:
        diagnostics = getattr(self.env, "last_diagnostics", None)
        tracks = getattr(diagnostics, "perception", None)
        if tracks is None or not hasattr(self.env, "safety_filter"):
            return
        predicted = self.env.safety_filter.perception.predict(
            SNAPSHOT_PREDICTION_STEPS, self.env.unwrapped.control_period
        )
        self.snapshots.append(
            {
                "time": float(self.env.unwrapped.sim_time),
                "pose": _floats(self.env.unwrapped.odometry_pose),
                "ellipses": _floats(tracks.ellipses),
                "is_dynamic": [bool(v) for v in tracks.is_dynamic],
                "predicted": _floats(np.asarray(predicted)[:, -1]) if len(predicted) else [],
            }
        )


def _floats(array: Any) -> Any:
    return np.round(np.asarray(array, dtype=np.float64), 6).tolist()


def run_job(job_data: dict[str, Any], plugins: Sequence[str] = ()) -> dict[str, Any]:
    """Run one episode (``Job.to_dict()`` in) and return its JSON-ready payload.

    Top-level and argument-picklable, for process pools and Ray; ``plugins`` (module names
    or ``.py`` paths) are imported first, as a fresh worker process needs the ones that
    registered the job's method (:func:`zcbf_gym.plugins.load_plugins`). The payload holds the
    job, its key, the summary (``EpisodeRecord.summary()`` plus the controller time, the
    straight-line lower bound of the time and the ratio to it), the per-step columns of
    :data:`STEP_COLUMNS`, the obstacles and perception snapshots.
    """
    import time as _time

    from zcbf_gym.evaluation import run_episode
    from zcbf_gym.evaluation.methods import get_method
    from zcbf_gym.plugins import load_plugins
    from zcbf_gym.policies import make_policy

    started = _time.perf_counter()
    load_plugins(plugins)
    job = Job.from_dict(job_data)
    spec = get_method(job.method)
    env = make_job_env(job)
    try:
        policy = _SnapshotPolicy(make_policy(job.policy or spec.policy, env), env)
        record = run_episode(env, policy, seed=job.seed)
        robot = env.unwrapped.robot
        start = np.asarray(env.unwrapped.scenario.start[:2], dtype=np.float64)
        arena = list(env.unwrapped.scenario.arena.bounds)
    finally:
        env.close()
    controller = np.nan_to_num(record.filter_solve_times, nan=0.0)
    if spec.nominal_counts:
        controller = controller + record.policy_times
    summary = record.summary()
    legs = np.diff(np.vstack((start, record.goals)), axis=0)
    lower_bound = float(np.sum(np.hypot(legs[:, 0], legs[:, 1])) / robot.v_max)
    summary.update(
        method=job.method,
        label=spec.label,
        policy=job.policy or spec.policy,
        scenario=job.scenario,
        controller_time=_stats(controller),
        lower_bound_time=lower_bound,
        time_ratio=(summary["time"] / lower_bound) if record.success and lower_bound else None,
        intervention_rate=summary["interventions"] / max(1, summary["steps"]),
    )
    steps = {
        "time": record.times, "x": record.poses[1:, 0], "y": record.poses[1:, 1],
        "theta": record.poses[1:, 2], "v_nominal": record.u_nominal[:, 0],
        "w_nominal": record.u_nominal[:, 1], "v": record.u_executed[:, 0],
        "w": record.u_executed[:, 1], "policy_time": record.policy_times,
        "solve_time": record.filter_solve_times, "step_time": record.filter_step_times,
        "controller_time": controller, "min_clearance": record.min_clearance,
        "h_min": record.h_min,
    }  # fmt: skip
    step_data: dict[str, Any] = {name: _floats(values) for name, values in steps.items()}
    step_data["mode"] = [str(m) for m in record.modes]
    step_data["status"] = [str(s) for s in record.statuses]
    step_data["intervened"] = [bool(v) for v in record.intervened]
    moving = np.flatnonzero(record.obstacle_moving)
    return {
        "key": job_key(job),
        "job": job.to_dict(),
        "summary": summary,
        "start": _floats(record.poses[0]),
        "goals": _floats(record.goals),
        "arena": arena,
        "robot": {
            "radius": robot.radius,
            "v_min": robot.v_min,
            "v_max": robot.v_max,
            "w_max": robot.w_max,
        },
        "obstacles": {
            "outlines": [_floats(o) for o in record.start_outlines],
            "moving": [bool(v) for v in record.obstacle_moving],
            "moving_paths": {str(i): _floats(record.obstacle_positions[:, i]) for i in moving},
        },
        "snapshots": policy.snapshots,
        "steps": step_data,
        "wall_time": _time.perf_counter() - started,
    }


def _stats(values: np.ndarray) -> dict[str, float] | None:
    values = values[np.isfinite(values)]
    if not len(values):
        return None
    return {"mean": float(np.mean(values)), "median": float(np.median(values)),
            "p95": float(np.percentile(values, 95)), "max": float(np.max(values))}  # fmt: skip


@dataclass
class RunReport:
    """What :func:`run_jobs` did: keys run now, keys skipped (already on disk), the index."""

    ran: list[str]
    skipped: list[str]
    index: list[dict[str, Any]]
    out: Path


def run_jobs(
    jobs: Iterable[Job],
    out: Path | str,
    *,
    backend: str = "process",
    workers: int | None = None,
    ray_address: str | None = None,
    progress: bool = True,
    plugins: Sequence[str] | None = None,
) -> RunReport:
    """Run the jobs not yet on disk in ``out`` and write episodes and the index.

    Args:
        jobs: the episodes; duplicates (same key) run once.
        out: results folder (created).
        backend: ``"serial"`` (in this process), ``"process"`` (a forkserver process pool)
            or ``"ray"`` (Ray tasks; ``ray_address`` ``"local"`` starts a local instance with
            ``workers`` CPUs, anything else is passed to ``ray.init(address=...)``).
        workers: parallel episodes (default: the CPU count).
        ray_address: for the Ray backend.
        progress: show a tqdm bar over the episodes.
        plugins: imported by every worker before its episodes (default: the plugins
            loaded in this process, :func:`zcbf_gym.plugins.loaded_plugins`).
    """
    check_choice("", "backend", backend, BACKENDS)
    if workers is not None:
        check_int("", "workers", workers, low=1)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    unique = {job_key(job): job for job in jobs}
    done = {key: p for key in unique if (p := load_episode(out, key)) is not None}
    todo = [job.to_dict() for key, job in unique.items() if key not in done]
    logger.info("%d episodes: %d on disk, %d to run", len(unique), len(done), len(todo))
    payloads = dict(done)
    ran: list[str] = []
    if plugins is None:
        from zcbf_gym.plugins import loaded_plugins

        plugins = loaded_plugins()
    for payload in _execute(todo, backend, workers, ray_address, progress, tuple(plugins)):
        write_episode(out, payload)
        payloads[payload["key"]] = payload
        ran.append(payload["key"])
    rows = [index_row(payloads[key]) for key in unique]
    write_index(out, rows)
    return RunReport(ran=ran, skipped=sorted(done), index=rows, out=out)


def _execute(
    todo: list[dict[str, Any]],
    backend: str,
    workers: int | None,
    ray_address: str | None,
    progress: bool,
    plugins: tuple[str, ...],
) -> Iterable[dict[str, Any]]:
    from tqdm.auto import tqdm

    bar = tqdm(total=len(todo), unit="episode", disable=not progress or not todo)
    try:
        if backend == "serial" or not todo:
            for job in todo:  # in this process: its plugins are loaded already
                yield run_job(job)
                bar.update(1)
        elif backend == "process":
            yield from _process_pool(todo, workers, bar, plugins)
        else:
            yield from _ray_tasks(todo, workers, ray_address, bar, plugins)
    finally:
        bar.close()


def _process_pool(
    todo: list[dict[str, Any]], workers: int | None, bar: Any, plugins: tuple[str, ...]
) -> Any:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    count = min(len(todo), workers or os.cpu_count() or 1)
    # forkserver: workers start clean (no inherited CasADi/pymunk state or threads).
    context = multiprocessing.get_context("forkserver")
    with ProcessPoolExecutor(max_workers=count, mp_context=context) as pool:
        futures = [pool.submit(run_job, job, plugins) for job in todo]
        for future in as_completed(futures):
            yield future.result()
            bar.update(1)


def _ray_tasks(
    todo: list[dict[str, Any]],
    workers: int | None,
    address: str | None,
    bar: Any,
    plugins: tuple[str, ...],
) -> Any:
    try:
        import ray
    except ImportError as error:  # pragma: no cover - depends on the extra
        raise ImportError(
            "the Ray backend needs ray: pip install 'zcbf_gym[distributed]'"
        ) from error
    started_here = not ray.is_initialized()
    if started_here:
        if address in (None, "local"):
            ray.init(num_cpus=workers or os.cpu_count(), include_dashboard=False,
                     log_to_driver=False)  # fmt: skip
        else:
            ray.init(address=address, log_to_driver=False)
    try:
        task = ray.remote(num_cpus=1)(run_job)
        pending = [task.remote(job, plugins) for job in todo]
        while pending:
            finished, pending = ray.wait(pending, num_returns=1)
            yield ray.get(finished[0])
            bar.update(1)
    finally:
        if started_here:
            ray.shutdown()
