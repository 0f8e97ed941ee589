"""Jobs, their keys and the results folder: episode files and the index.

A :class:`Job` names one episode (method, scenario, seed, time limit, generator settings
for random scenarios). Keys hash the job and the method's settings (:func:`job_key`), so a
finished episode's file ``<out>/episodes/<key>.json`` (summary, per-step arrays, obstacles,
perception snapshots; plus ``<key>.csv``, one row per step) makes later runs skip it. The
index ``<out>/index.json`` / ``index.csv`` has one flat row per episode (:func:`index_row`).
Payloads are identical whichever backend ran them, except the wall-clock timing fields
(:data:`TIMING_FIELDS`, removed by :func:`strip_timings`). Running jobs: :mod:`runner`.
"""

from __future__ import annotations

import csv
import functools
import hashlib
import json
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from zcbf_gym.common.validation import check_choice, check_str, check_typed_fields

#: Bump when a method's behaviour changes in a way the hashed settings do not show.
RESULTS_VERSION = 1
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
        policy: the nominal policy, replacing the method's own (``""``: keep it): a
            :data:`~zcbf_gym.policies.POLICIES` name or ``"ppo:<model.zip>"`` for a
            model saved by ``zcbf-gym train``. Only for the methods that filter a nominal
            input (``cbf-zone``, ``mpc-zone``, ``cbf-all``, ``none``).
        barrier: the filter's barrier, ``FilterConfig.distance_model`` (``""``: the
            default, ``"radial"``): a registered barrier name (a plugin's too, see
            :func:`zcbf_gym.control.barriers.register_barrier`). Not for ``nmpc-cbf``,
            whose barrier is learned.
    """

    method: str
    scenario: str
    seed: int
    max_steps: int
    generator: tuple[tuple[str, Any], ...] = field(default_factory=tuple)
    policy: str = ""
    barrier: str = ""

    def __post_init__(self) -> None:
        from zcbf_gym.evaluation.methods import get_method

        spec = get_method(self.method)
        check_str("Job", "policy", self.policy)
        if self.policy and not spec.nominal_counts:
            raise ValueError(
                f"Job.policy: method {self.method!r} plans toward the goal itself and takes no "
                f"nominal policy; a policy applies to {', '.join(nominal_methods())}"
            )
        check_typed_fields(self, {"seed": {"low": 0}, "max_steps": {"low": 1}})
        self._check_barrier(spec.takes_barrier)
        object.__setattr__(self, "generator", tuple(sorted(dict(self.generator).items())))

    def _check_barrier(self, takes_barrier: bool) -> None:
        from zcbf_gym.control.barriers import barrier_names

        check_str("Job", "barrier", self.barrier)
        if not self.barrier:
            return
        if not takes_barrier:
            raise ValueError(
                f"Job.barrier: method {self.method!r} learns its barrier from the scans and "
                "takes no ellipse barrier"
            )
        check_choice("Job", "barrier", self.barrier, barrier_names())

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["generator"] = dict(self.generator)
        if not self.barrier:  # the default: payloads and keys stay as before the field
            del data["barrier"]
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Job:
        return cls(
            data["method"],
            data["scenario"],
            int(data["seed"]),
            int(data["max_steps"]),
            tuple(dict(data.get("generator", {})).items()),
            str(data.get("policy", "")),
            str(data.get("barrier", "")),
        )


def nominal_methods() -> list[str]:
    """The methods that filter a nominal policy's input (and so accept ``Job.policy``)."""
    from zcbf_gym.evaluation.methods import METHODS

    return [name for name, spec in METHODS.items() if spec.nominal_counts]


def _policy_settings(policy: str) -> str:
    """A saved model's content hash: retraining into the same path changes the key."""
    from zcbf_gym.policies import MODEL_POLICY_PREFIX

    if not policy.startswith(MODEL_POLICY_PREFIX):
        return policy
    model = Path(policy[len(MODEL_POLICY_PREFIX) :])
    try:
        stat = model.stat()
    except OSError:
        return policy
    return _file_digest(str(model), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=32)
def _file_digest(path: str, mtime_ns: int, size: int) -> str:
    """SHA-1 of a file, read once per (path, modification time, size): every job of an
    evaluation hashes the same model."""
    return hashlib.sha1(Path(path).read_bytes()).hexdigest()


def _method_settings(method: str) -> str:
    """What the method's behaviour depends on besides the job (hashed into the key)."""
    from zcbf_gym.control.config import FilterConfig
    from zcbf_gym.control.learned_cbf import LearnedCBFConfig
    from zcbf_gym.control.methods import (
        BUILTIN_FILTER_METHODS,
        filter_method_names,
        get_filter_method,
    )
    from zcbf_gym.evaluation.methods import WALL_SLOTS, get_method

    spec = get_method(method)
    settings = repr(LearnedCBFConfig()) if method == "nmpc-cbf" else repr(FilterConfig())
    text = f"{RESULTS_VERSION}|{spec.policy}|{WALL_SLOTS}|{settings}"
    if method not in BUILTIN_FILTER_METHODS and method in filter_method_names():
        # A plugin's method: its declaration too, so re-registering the name with other
        # behaviour (replace=True) does not resume the old results. (The built-ins' keys
        # stay what they were before the registry existed.)
        text += "|" + repr(get_filter_method(method))
    return text


def job_key(job: Job) -> str:
    """File-safe key ``<method>__<scenario>__s<seed>__<hash>`` of the job and its settings."""
    data = job.to_dict()
    if not data["policy"]:
        # Jobs without a policy override keep the keys they had before the field existed.
        del data["policy"]
    text = json.dumps(data, sort_keys=True) + _method_settings(job.method)
    if job.policy:
        text += "|" + _policy_settings(job.policy)
    digest = hashlib.sha1(text.encode()).hexdigest()[:10]
    scenario = "".join(c if c.isalnum() or c in "-_." else "_" for c in Path(job.scenario).stem)
    return f"{job.method}__{scenario}__s{job.seed}__{digest}"


def strip_timings(payload: Any) -> Any:
    """The payload without wall-clock fields (:data:`TIMING_FIELDS`): what must not vary."""
    if isinstance(payload, dict):
        return {k: strip_timings(v) for k, v in payload.items() if k not in TIMING_FIELDS}
    if isinstance(payload, list):
        return [strip_timings(v) for v in payload]
    return payload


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
    "key", "method", "label", "policy", "scenario", "seed", "max_steps", "success", "collisions",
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
