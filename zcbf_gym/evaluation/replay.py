"""Replay a real recording through the perception (and optionally the safety filter).

``zcbf-gym replay <bag or log>`` calls :func:`replay`: every scan of a ROS bag or CARMEN
log (:func:`zcbf_gym.perception.readers.read_recording`) goes through
:class:`~zcbf_gym.perception.pipeline.LocalPerception` at its sensor pose, or through a
:class:`~zcbf_gym.control.filter.SafetyFilter` holding a constant nominal command. It
writes ``scans.csv`` (one row per scan: points, clusters, tracks, dynamic tracks, time),
``summary.json`` (the share of dynamic track-frames, time per scan) and, with the ``plot``
extra, ``tracks.png`` and ``tracks.gif``: the scan points with the tracked ellipses, green
static and red dynamic.

The perception is configured for the recording (:func:`recording_config`: its scan
period, and pose-error terms for recorded poses). A recording without any pose (the
shared bag of a standing robot) is replayed at ``default_pose``; in a recording with
poses, a scan whose pose is missing (before the first transform, in a gap) is skipped and
counted.
"""

from __future__ import annotations

import csv
import json
import logging
from dataclasses import dataclass, field
from itertools import islice
from pathlib import Path
from typing import Any

import numpy as np

from zcbf_gym.common.robot_spec import RobotSpec
from zcbf_gym.common.validation import check_int
from zcbf_gym.perception.config import RECORDED_POSE_ERROR, PerceptionConfig
from zcbf_gym.perception.pipeline import LocalPerception
from zcbf_gym.perception.readers import read_recording
from zcbf_gym.perception.recording import RecordedScan
from zcbf_gym.perception.types import PerceptionResult

logger = logging.getLogger(__name__)

CSV_FIELDS = (
    "index",
    "stamp",
    "n_points",
    "n_clusters",
    "n_tracks",
    "n_dynamic",
    "time_ms",
    "filter_mode",
    "filter_status",
    "v",
    "w",
)


@dataclass
class ReplayReport:
    """What :func:`replay` measured and wrote."""

    out: Path
    summary: dict[str, Any]
    rows: list[dict[str, Any]] = field(repr=False)


def replay(
    path: str | Path,
    out: str | Path,
    *,
    config: PerceptionConfig | None = None,
    robot: RobotSpec | None = None,
    command: tuple[float, float] | None = None,
    max_scans: int | None = None,
    default_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
    figures: bool = True,
    frames: int = 150,
    reader_options: dict[str, Any] | None = None,
    backend: str = "numba",
) -> ReplayReport:
    """Run every scan of the recording at ``path`` through the perception; write to ``out``.

    Args:
        path: a ROS bag or CARMEN log.
        out: output folder (created).
        config: perception parameters; ``None`` builds them for the recording
            (:func:`recording_config`).
        robot: the robot for the filter (needed with ``command``).
        command: a constant nominal ``(v [m/s], w [rad/s])`` to filter, or ``None`` for
            perception only.
        max_scans: stop after this many scans (>= 1), ``None`` for all.
        default_pose: sensor pose for a recording without poses.
        figures: write ``tracks.png`` and ``tracks.gif`` (needs matplotlib and pillow).
        frames: most animation frames (>= 1); scans are subsampled evenly to fit.
        reader_options: keywords for the reader (e.g. ``{"world_frame": "map"}``).
        backend: the perception backend of a config built here.
    """
    if max_scans is not None:
        max_scans = check_int("", "max_scans", max_scans, low=1)
    if command is not None and robot is None:
        raise ValueError("robot is needed to filter a command")
    scans = list(islice(read_recording(path, **(reader_options or {})), max_scans))
    if not scans:
        raise ValueError(f"{path} holds no scans")
    any_pose = any(s.pose is not None for s in scans)
    if config is None:
        config = recording_config(scans, any_pose, backend)
    step = _stepper(config, robot, command)
    start_stamp = scans[0].stamp
    rows, frames_kept, skipped = [], [], 0
    keep_every = max(1, len(scans) // max(1, frames))
    for index, recorded in enumerate(scans):
        pose = recorded.pose if any_pose else np.asarray(default_pose, dtype=np.float64)
        if pose is None:
            skipped += 1
            continue
        result, extra = step(recorded, pose, recorded.stamp - start_stamp)
        rows.append(_row(index, recorded, result, extra))
        if figures and index % keep_every == 0:
            frames_kept.append((pose, result))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary = _summary(path, rows, skipped, any_pose, config)
    _write(out, rows, summary)
    if figures and frames_kept:
        from zcbf_gym.evaluation.replay_figures import write_figures

        write_figures(out, frames_kept)
    return ReplayReport(out=out, summary=summary, rows=rows)


def recording_config(
    scans: list[RecordedScan], any_pose: bool, backend: str = "numba"
) -> PerceptionConfig:
    """Perception parameters for a recording: its median scan period
    (:meth:`PerceptionConfig.for_scan_period`, so a 4 Hz or 0.5 Hz log keeps the 10 Hz
    defaults' durations) and, where the poses are recorded ones (SLAM, odometry, /tf),
    the pose-error terms of :data:`~zcbf_gym.perception.config.RECORDED_POSE_ERROR` and
    ``pose_beam="first"``: a recorded pose belongs to the scan's stamp, beam 0's time (as
    ROS defines it), which the deskewing of scans with a ``time_increment`` needs."""
    stamps = np.array([s.stamp for s in scans])
    steps = np.diff(stamps)
    steps = steps[steps > 0.0]
    period = float(np.median(steps)) if steps.size else PerceptionConfig().scan_period
    overrides: dict[str, Any] = {**RECORDED_POSE_ERROR, "pose_beam": "first"} if any_pose else {}
    return PerceptionConfig.for_scan_period(period, backend=backend, **overrides)


def _stepper(config: PerceptionConfig, robot: RobotSpec | None, command: Any) -> Any:
    if command is None:
        perception = LocalPerception(config)

        def perceive(recorded: RecordedScan, pose: np.ndarray, time: float) -> Any:
            return perception.update(recorded.scan, pose, time), {}

        return perceive
    from zcbf_gym.control import FilterConfig, SafetyFilter

    safety = SafetyFilter(robot, FilterConfig(perception=config))
    u_nominal = np.asarray(command, dtype=np.float64)

    def filtered(recorded: RecordedScan, pose: np.ndarray, time: float) -> Any:
        u_safe, diagnostics = safety.filter(u_nominal, recorded.scan, pose, time)
        extra = {
            "filter_mode": diagnostics.mode,
            "filter_status": diagnostics.status,
            "v": float(u_safe[0]),
            "w": float(u_safe[1]),
            "time_total": diagnostics.total_time,
        }
        return diagnostics.perception, extra

    return filtered


def _row(index: int, recorded: RecordedScan, result: PerceptionResult | None, extra: dict) -> dict:
    diagnostics = result.diagnostics if result is not None else {}
    time_total = extra.pop("time_total", diagnostics.get("time_total", float("nan")))
    return {
        "index": index,
        "stamp": recorded.stamp,
        "n_points": diagnostics.get("n_points", 0),
        "n_clusters": diagnostics.get("n_clusters", 0),
        "n_tracks": 0 if result is None else result.num_tracks,
        "n_dynamic": 0 if result is None else int(result.is_dynamic.sum()),
        "time_ms": 1e3 * time_total,
        **{key: extra.get(key, "") for key in ("filter_mode", "filter_status", "v", "w")},
    }


def _summary(
    path: str | Path, rows: list[dict], skipped: int, any_pose: bool, config: PerceptionConfig
) -> dict[str, Any]:
    tracks = sum(r["n_tracks"] for r in rows)
    dynamic = sum(r["n_dynamic"] for r in rows)
    times = np.array([r["time_ms"] for r in rows])
    stamps = np.array([r["stamp"] for r in rows])
    return {
        "recording": str(path),
        "scans": len(rows),
        "skipped_without_pose": skipped,
        "poses": "recorded" if any_pose else "default",
        "duration_s": float(stamps[-1] - stamps[0]) if rows else 0.0,
        "track_frames": tracks,
        "dynamic_track_frames": dynamic,
        "dynamic_fraction": dynamic / tracks if tracks else 0.0,
        "time_per_scan_ms": {
            "median": float(np.median(times)),
            "p95": float(np.percentile(times, 95)),
            "max": float(times.max()),
        },
        "backend": config.backend,
    }


def _write(out: Path, rows: list[dict], summary: dict) -> None:
    with (out / "scans.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=CSV_FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
