"""One entry point for every reader of real data: :func:`read_recording` picks the reader
(a ROS bag or a CARMEN log) from the file name; both yield
:class:`~zcbf_gym.perception.recording.RecordedScan` values."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

from zcbf_gym.perception.carmen import read_carmen_log
from zcbf_gym.perception.recording import RecordedScan
from zcbf_gym.perception.rosbag import read_scans

CARMEN_SUFFIXES = (".log", ".log.gz", ".clf", ".clf.gz")


def read_recording(path: str | Path, **options: Any) -> Iterator[RecordedScan]:
    """Yield the scans of a ROS bag (``.bag`` file or ROS 2 bag folder) or a CARMEN log.

    ``options`` go to :func:`zcbf_gym.perception.rosbag.read_scans` or
    :func:`zcbf_gym.perception.carmen.read_carmen_log`.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ValueError: the file is neither a bag nor a CARMEN log (by its name).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no recording at {path}")
    name = path.name.lower()
    if any(name.endswith(suffix) for suffix in CARMEN_SUFFIXES):
        return read_carmen_log(path, **options)
    if name.endswith((".bag", ".db3", ".mcap")) or path.is_dir():
        return read_scans(path, **options)
    raise ValueError(
        f"{path}: not a recording this package reads (a ROS bag .bag, a ROS 2 bag folder, "
        f"or a CARMEN log {', '.join(CARMEN_SUFFIXES)})"
    )
