"""Read ``sensor_msgs/LaserScan`` messages from ROS 1 / ROS 2 bags (optional ``rosbags``).

Real recordings let the perception be tested on real sensor noise, dropouts and people,
without ROS installed: ``rosbags`` is pure Python.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from zcbf_gym.common.laser_scan import LaserScan

LASER_SCAN_TYPE = "sensor_msgs/msg/LaserScan"


def _any_reader() -> type:
    try:
        from rosbags.highlevel import AnyReader
    except ImportError as error:
        raise ImportError(
            "reading bags needs the optional dependency 'rosbags': install the 'test' extra "
            "(pip install 'zcbf_gym[test]') or run pip install rosbags"
        ) from error
    return AnyReader


def read_laser_scans(path: str | Path, topic: str = "/scan") -> Iterator[tuple[float, LaserScan]]:
    """Yield ``(timestamp [s], scan)`` for every LaserScan on ``topic``, in bag order.

    The timestamp is the message header's stamp (acquisition time of the first beam, as
    ROS defines it); where a recorder left the stamp at zero, the bag's receive time is
    used instead.

    Args:
        path: a ROS 1 ``.bag`` file or a ROS 2 bag directory.
        topic: the LaserScan topic.

    Raises:
        ImportError: ``rosbags`` is not installed.
        FileNotFoundError: ``path`` does not exist.
        ValueError: the bag has no ``topic``, or ``topic`` is not a LaserScan topic.
    """
    path = Path(path)
    reader_type = _any_reader()
    if not path.exists():
        raise FileNotFoundError(f"no bag at {path}")
    with reader_type([path]) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        if not connections:
            topics = sorted({c.topic for c in reader.connections})
            raise ValueError(f"topic {topic!r} not in {path}; it has {topics}")
        wrong = {c.msgtype for c in connections} - {LASER_SCAN_TYPE}
        if wrong:
            raise ValueError(f"topic {topic!r} carries {sorted(wrong)}, not {LASER_SCAN_TYPE}")
        for connection, receive_ns, raw in reader.messages(connections=connections):
            message = reader.deserialize(raw, connection.msgtype)
            stamp = message.header.stamp
            seconds = stamp.sec + stamp.nanosec * 1e-9
            if seconds == 0.0:
                seconds = receive_ns * 1e-9
            yield (
                seconds,
                LaserScan(
                    angle_min=float(message.angle_min),
                    angle_increment=float(message.angle_increment),
                    range_min=float(message.range_min),
                    range_max=float(message.range_max),
                    ranges=message.ranges,
                ),
            )
