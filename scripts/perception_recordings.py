"""The "real recordings" section of ``scripts/perception_report.py``.

Replays the shared real recordings (``../shared/data`` next to the repository) through the
perception as before this change ("main": the 10 Hz defaults with a fixed association
gate, ``association_speed=0``), with the 10 Hz defaults ("10 Hz"), with
``for_scan_period`` only ("period") and with the config for the recording's own scan
period and recorded poses ("after":
``PerceptionConfig.for_scan_period(median period, **RECORDED_POSE_ERROR)``), interleaved
scan by scan so that the timings compare:

- the CARMEN logs aces (all 440 scans, 0.5 Hz) and freiburg-079 (first 2000 scans, 4 Hz),
  static buildings seen from a moving robot: the share of dynamic track-frames, and of
  those the share that are thin ellipses (``b < 0.2 a``, wall chunks);
- the stationary bag (1265 scans, people walking by): walls static (a >= 0.3 m) and the
  people as ``tests/perception/test_rosbag.py`` measures them (tracks dynamic and seen for
  >= 2 s, and the share of them with a median speed of 0.3-2 m/s).

Time per scan is the median of the perception's ``time_total``, beside the median time of
``np.add`` on 8 floats (the yardstick of a shared machine).
"""

from __future__ import annotations

import itertools
import warnings
from pathlib import Path
from time import perf_counter

import numpy as np

from zcbf_gym.evaluation.replay import recording_config
from zcbf_gym.perception.config import PerceptionConfig
from zcbf_gym.perception.pipeline import LocalPerception
from zcbf_gym.perception.readers import read_recording
from zcbf_gym.perception.types import PerceptionResult

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
RECORDINGS = (
    ("aces", DATA / "carmen" / "aces-corrected.log.gz", None),
    ("freiburg-079", DATA / "carmen" / "freiburg-079-corrected.log.gz", 2000),
    ("stationary bag", DATA / "demo_stationary_simple_environment.bag", None),
)


class Tally:
    """Counts over one replay."""

    def __init__(self) -> None:
        self.frames = self.dynamic = self.thin_dynamic = 0
        self.wall_frames = self.wall_static = 0
        self.speeds: dict[int, list[float]] = {}
        self.times: list[float] = []

    def add(self, result: PerceptionResult) -> None:
        axes = result.semi_axes
        self.frames += result.num_tracks
        self.dynamic += int(result.is_dynamic.sum())
        self.thin_dynamic += int((result.is_dynamic & (axes[:, 1] < 0.2 * axes[:, 0])).sum())
        wall = axes[:, 0] >= 0.3
        self.wall_frames += int(wall.sum())
        self.wall_static += int((wall & ~result.is_dynamic).sum())
        seen = result.is_dynamic & result.seen
        for track_id, velocity in zip(result.ids[seen], result.velocities[seen], strict=True):
            self.speeds.setdefault(int(track_id), []).append(float(np.hypot(*velocity)))
        self.times.append(result.diagnostics["time_total"])

    def row(self) -> str:
        walkers = [np.median(v) for v in self.speeds.values() if len(v) >= 20]
        walking = np.mean([0.3 <= s <= 2.0 for s in walkers]) if walkers else float("nan")
        return (
            f"{100 * self.dynamic / max(self.frames, 1):9.2f} "
            f"{100 * self.thin_dynamic / max(self.dynamic, 1):7.1f} "
            f"{100 * self.wall_static / max(self.wall_frames, 1):8.2f} "
            f"{len(walkers):7d} {100 * walking:9.1f} {1e3 * np.median(self.times):9.3f}"
        )


def _yardstick() -> float:
    a, b, out = np.ones(8), np.ones(8), np.empty(8)
    times = []
    for _ in range(2000):
        start = perf_counter()
        np.add(a, b, out=out)
        times.append(perf_counter() - start)
    return float(np.median(times))


def report_recordings() -> None:
    """Print the before/after table (skips a recording that is not present)."""
    print(
        f"\n{'recording':>15} {'config':>6} {'scans':>5} {'period':>6} {'dynamic %':>9} "
        f"{'thin %':>7} {'walls %':>8} {'walkers':>7} {'walking %':>9} {'ms/scan':>9}"
    )
    for name, path, limit in RECORDINGS:
        if not path.is_file():
            print(f"{name:>15} missing: {path}")
            continue
        scans = list(itertools.islice(read_recording(path), limit))
        period = float(np.median(np.diff([s.stamp for s in scans])))
        configs = {
            "main": PerceptionConfig(association_speed=0.0),
            "10 Hz": PerceptionConfig(),
            "period": PerceptionConfig.for_scan_period(period),
            "after": recording_config(scans, any_pose=True),
        }
        perceptions = {key: LocalPerception(config) for key, config in configs.items()}
        tallies = {key: Tally() for key in configs}
        origin = np.zeros(3)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the 10 Hz configs warn of the slow logs, once
            for recorded in scans:
                pose = origin if recorded.pose is None else recorded.pose
                for key, perception in perceptions.items():
                    tallies[key].add(perception.update(recorded.scan, pose, recorded.stamp))
        for key, tally in tallies.items():
            print(f"{name:>15} {key:>6} {len(scans):5d} {period:6.3f} {tally.row()}")
    print(f"np.add on 8 floats: {1e6 * _yardstick():.3f} us (yardstick)")


if __name__ == "__main__":
    report_recordings()
