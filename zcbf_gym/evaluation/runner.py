"""Methods x scenarios x seeds: run episodes in parallel, record them, resume where left off.

A :class:`Job` names one episode (method, scenario, seed, time limit, generator settings
for random scenarios). :func:`run_job` is a top-level, picklable function that builds its
own env, safety layer and policy, runs the episode and returns a JSON-ready payload, so it
runs the same in-process, in a spawned/forkserver worker process or as a Ray task.
:func:`run_jobs` writes every payload to ``<out>/episodes/<key>.json`` (summary, per-step
arrays, obstacles, perception snapshots) plus ``<key>.csv`` (one row per step) as it
arrives, and the index ``<out>/index.json`` / ``index.csv`` at the end. Keys hash the job
and the method's settings (:func:`job_key`); a finished episode's file makes later runs
skip it. Every control decision uses simulated time only, so payloads are identical
whichever backend ran them, except the wall-clock timing fields (:data:`TIMING_FIELDS`).
"""

from __future__ import annotations

import csv
import hashlib
import json
import logging
import os
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

logger = logging.getLogger(__name__)

#: Bump when a method's behaviour changes in a way the hashed settings do not show.
RESULTS_VERSION = 1
#: Perception snapshots (tracked + predicted ellipses) every this many steps (figures).
SNAPSHOT_EVERY = 50
SNAPSHOT_PREDICTION_STEPS = 10
#: Per-step and summary fields that hold wall-clock timings (differ between runs).
TIMING_FIELDS = (
    "policy_time",
    "solve_time",
    "step_time",
    "controller_time",
    "filter_solve_time",
    "filter_step_time",
    "wall_time",
)
STEP_COLUMNS = (
    "time", "x", "y", "theta", "v_nominal", "w_nominal", "v", "w", "mode", "status",
    "policy_time", "solve_time", "step_time", "controller_time", "min_clearance", "h_min",
    "intervened",
)  # fmt: skip
BACKENDS = ("serial", "process", "ray")


@dataclass(frozen=True)
class Job:
    """One episode to run.

    Args:
        method: a :data:`~zcbf_gym.evaluation.methods.METHODS` name.
        scenario: a layout name, a scenario file, or a label for a random scenario.
        seed: reset seed (for random scenarios it draws the scenario).
        max_steps: time limit in control steps (>= 1).
        generator: settings of the random generator (``n_static``, ``n_dynamic``, ...);
            empty for named layouts and files. With settings the env's scenario is
            ``"random"`` and ``scenario`` is only the label.
    """

    method: str
    scenario: str
    seed: int
    max_steps: int
    generator: tuple[tuple[str, Any], ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        from zcbf_gym.evaluation.methods import get_method

        get_method(self.method)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"Job.seed must be an int >= 0, got {self.seed!r}")
        if isinstance(self.max_steps, bool) or not isinstance(self.max_steps, int):
            raise ValueError(f"Job.max_steps must be an int >= 1, got {self.max_steps!r}")
        if self.max_steps < 1:
            raise ValueError(f"Job.max_steps must be an int >= 1, got {self.max_steps}")
        object.__setattr__(self, "generator", tuple(sorted(dict(self.generator).items())))

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["generator"] = dict(self.generator)
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Job:
        return cls(
            data["method"],
            data["scenario"],
            int(data["seed"]),
            int(data["max_steps"]),
            tuple(dict(data.get("generator", {})).items()),
        )


def _method_settings(method: str) -> str:
    """What the method's behaviour depends on besides the job (hashed into the key)."""
    from zcbf_gym.control.config import FilterConfig
    from zcbf_gym.control.learned_cbf import LearnedCBFConfig
    from zcbf_gym.evaluation.methods import WALL_SLOTS, get_method

    spec = get_method(method)
    settings = repr(LearnedCBFConfig()) if method == "nmpc-cbf" else repr(FilterConfig())
    return f"{RESULTS_VERSION}|{spec.policy}|{WALL_SLOTS}|{settings}"


def job_key(job: Job) -> str:
    """File-safe key ``<method>__<scenario>__s<seed>__<hash>`` of the job and its settings."""
    text = json.dumps(job.to_dict(), sort_keys=True) + _method_settings(job.method)
    digest = hashlib.sha1(text.encode()).hexdigest()[:10]
    scenario = "".join(c if c.isalnum() or c in "-_." else "_" for c in Path(job.scenario).stem)
    return f"{job.method}__{scenario}__s{job.seed}__{digest}"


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
    from zcbf_gym.evaluation.methods import get_method

    gym.register_envs(zcbf_gym)
    if job.generator:
        env = gym.make("zcbf_gym/Navigation-v0", scenario="random",
                       max_episode_steps=job.max_steps, **dict(job.generator))  # fmt: skip
    else:
        env = gym.make("zcbf_gym/Navigation-v0", scenario=job.scenario,
                       max_episode_steps=job.max_steps)  # fmt: skip
    return get_method(job.method).wrap(env, _num_obstacles(job))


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


def run_job(job_data: dict[str, Any]) -> dict[str, Any]:
    """Run one episode (``Job.to_dict()`` in) and return its JSON-ready payload.

    Top-level and argument-picklable, for process pools and Ray. The payload holds the
    job, its key, the summary (``EpisodeRecord.summary()`` plus the controller time, the
    straight-line lower bound of the time and the ratio to it), the per-step columns of
    :data:`STEP_COLUMNS`, the obstacles and perception snapshots.
    """
    import time as _time

    from zcbf_gym.evaluation import make_policy, run_episode
    from zcbf_gym.evaluation.methods import get_method

    started = _time.perf_counter()
    job = Job.from_dict(job_data)
    spec = get_method(job.method)
    env = make_job_env(job)
    try:
        policy = _SnapshotPolicy(make_policy(spec.policy, env), env)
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


def strip_timings(payload: Any) -> Any:
    """The payload without wall-clock fields (:data:`TIMING_FIELDS`): what must not vary."""
    if isinstance(payload, dict):
        return {k: strip_timings(v) for k, v in payload.items() if k not in TIMING_FIELDS}
    if isinstance(payload, list):
        return [strip_timings(v) for v in payload]
    return payload


@dataclass
class RunReport:
    """What :func:`run_jobs` did: keys run now, keys skipped (already on disk), the index."""

    ran: list[str]
    skipped: list[str]
    index: list[dict[str, Any]]
    out: Path


def episode_path(out: Path, key: str) -> Path:
    return Path(out) / "episodes" / f"{key}.json"


def write_episode(out: Path, payload: dict[str, Any]) -> Path:
    """Write ``<key>.json`` atomically (a partial file never counts as done) and ``<key>.csv``."""
    target = episode_path(out, payload["key"])
    target.parent.mkdir(parents=True, exist_ok=True)
    steps = payload["steps"]
    with target.with_suffix(".csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(STEP_COLUMNS)
        writer.writerows(zip(*(steps[name] for name in STEP_COLUMNS), strict=True))
    temporary = target.with_suffix(".json.tmp")
    temporary.write_text(json.dumps(payload))
    os.replace(temporary, target)
    return target


def load_episode(out: Path, key: str) -> dict[str, Any] | None:
    """The finished episode ``key`` in ``out``, or None if absent or unreadable."""
    path = episode_path(out, key)
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


INDEX_COLUMNS = (
    "key", "method", "label", "scenario", "seed", "max_steps", "success", "collisions",
    "goals_reached", "num_goals", "time", "lower_bound_time", "time_ratio", "min_clearance",
    "interventions", "intervention_rate", "controller_time_mean", "filter_solve_time_mean",
    "filter_step_time_mean", "goal_times",
)  # fmt: skip


def index_row(payload: dict[str, Any]) -> dict[str, Any]:
    """One flat index row of an episode payload (tables read these)."""
    summary, job = payload["summary"], payload["job"]

    def mean(name: str) -> float | None:
        stats = summary.get(name)
        return None if stats is None else stats["mean"]

    row = {name: summary.get(name) for name in INDEX_COLUMNS}
    row.update(
        key=payload["key"], seed=job["seed"], max_steps=job["max_steps"],
        scenario=job["scenario"], controller_time_mean=mean("controller_time"),
        filter_solve_time_mean=mean("filter_solve_time"),
        filter_step_time_mean=mean("filter_step_time"), goal_times=summary["goal_times"],
        generator=job.get("generator", {}),
    )  # fmt: skip
    return row


def write_index(out: Path, rows: Sequence[dict[str, Any]]) -> None:
    out = Path(out)
    (out / "index.json").write_text(json.dumps(list(rows), indent=1) + "\n")
    with (out / "index.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=INDEX_COLUMNS, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({**row, "goal_times": " ".join(f"{t:g}" for t in row["goal_times"])})


def run_jobs(
    jobs: Iterable[Job],
    out: Path | str,
    *,
    backend: str = "process",
    workers: int | None = None,
    ray_address: str | None = None,
    progress: bool = True,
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
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise ValueError(f"workers must be an int >= 1, got {workers!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    unique = {job_key(job): job for job in jobs}
    done = {key: p for key in unique if (p := load_episode(out, key)) is not None}
    todo = [job.to_dict() for key, job in unique.items() if key not in done]
    logger.info("%d episodes: %d on disk, %d to run", len(unique), len(done), len(todo))
    payloads = dict(done)
    ran: list[str] = []
    for payload in _execute(todo, backend, workers, ray_address, progress):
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
) -> Iterable[dict[str, Any]]:
    from tqdm.auto import tqdm

    bar = tqdm(total=len(todo), unit="episode", disable=not progress or not todo)
    try:
        if backend == "serial" or not todo:
            for job in todo:
                yield run_job(job)
                bar.update(1)
        elif backend == "process":
            yield from _process_pool(todo, workers, bar)
        else:
            yield from _ray_tasks(todo, workers, ray_address, bar)
    finally:
        bar.close()


def _process_pool(todo: list[dict[str, Any]], workers: int | None, bar: Any) -> Any:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    count = min(len(todo), workers or os.cpu_count() or 1)
    # forkserver: workers start clean (no inherited CasADi/pymunk state or threads).
    context = multiprocessing.get_context("forkserver")
    with ProcessPoolExecutor(max_workers=count, mp_context=context) as pool:
        futures = [pool.submit(run_job, job) for job in todo]
        for future in as_completed(futures):
            yield future.result()
            bar.update(1)


def _ray_tasks(
    todo: list[dict[str, Any]], workers: int | None, address: str | None, bar: Any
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
        pending = [task.remote(job) for job in todo]
        while pending:
            finished, pending = ray.wait(pending, num_returns=1)
            yield ray.get(finished[0])
            bar.update(1)
    finally:
        if started_here:
            ray.shutdown()
