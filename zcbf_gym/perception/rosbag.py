"""Read ``sensor_msgs/LaserScan`` messages and the sensor's pose from ROS 1 / ROS 2 bags.

Real recordings let the perception be tested on real sensor noise, dropouts and people,
and let users replay their own robot, without ROS installed: ``rosbags`` (an optional
dependency, imported only when a bag is read) is pure Python.

The sensor pose in the world frame comes from one of:

- ``"tf"``: the /tf and /tf_static transforms (e.g. ``odom -> base_link -> laser``), every
  moving edge interpolated at the scan's stamp (:class:`~.transforms.TransformBuffer`);
- ``"odometry"``: a ``nav_msgs/Odometry`` topic (the base pose in its ``header.frame_id``)
  plus ``mount``, the laser's fixed pose in the base frame;
- ``"none"``: no pose (a standing robot: pass a constant pose to the perception).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.common.validation import check_choice, check_reals
from zcbf_gym.perception.recording import RecordedScan
from zcbf_gym.perception.transforms import TransformBuffer, compose, quaternion_yaw

LASER_SCAN_TYPE = "sensor_msgs/msg/LaserScan"
ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
TF_TYPE = "tf2_msgs/msg/TFMessage"
TF_TOPICS = ("/tf", "/tf_static")
POSE_SOURCES = ("auto", "tf", "odometry", "none")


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
    used instead. :func:`read_scans` gives the frame id and the sensor pose as well.

    Raises:
        ImportError: ``rosbags`` is not installed.
        FileNotFoundError: ``path`` does not exist.
        ValueError: the bag has no ``topic``, or ``topic`` is not a LaserScan topic.
    """
    for recorded in read_scans(path, topic, pose_source="none"):
        yield recorded.stamp, recorded.scan


def read_scans(
    path: str | Path,
    topic: str = "/scan",
    *,
    pose_source: str = "auto",
    world_frame: str = "odom",
    odometry_topic: str = "/odom",
    mount: tuple[float, float, float] = (0.0, 0.0, 0.0),
    max_gap: float = 1.0,
) -> Iterator[RecordedScan]:
    """Yield every LaserScan on ``topic`` with its stamp, frame id and world-frame pose.

    Args:
        path: a ROS 1 ``.bag`` file or a ROS 2 bag directory.
        topic: the LaserScan topic.
        pose_source: one of :data:`POSE_SOURCES`; ``"auto"`` takes ``"tf"`` when the bag
            has /tf, else ``"odometry"`` when it has ``odometry_topic``, else ``"none"``.
        world_frame: the frame the poses are given in (``"odom"``, ``"map"``, ...).
        odometry_topic: the ``nav_msgs/Odometry`` topic for ``"odometry"``.
        mount: the laser's pose ``(x [m], y [m], yaw [rad])`` in the odometry's child
            (base) frame, for ``"odometry"``.
        max_gap: longest gap [s] between two transforms that is interpolated.

    A scan whose pose cannot be looked up (before the first transform, in a gap, or with
    no chain from ``world_frame`` to its frame) comes with ``pose=None``.

    Raises:
        ImportError: ``rosbags`` is not installed.
        FileNotFoundError: ``path`` does not exist.
        ValueError: bad arguments, a missing topic, or a topic of the wrong type.
    """
    path = Path(path)
    reader_type = _any_reader()
    if not path.exists():
        raise FileNotFoundError(f"no bag at {path}")
    check_choice("", "pose_source", pose_source, POSE_SOURCES)
    mount_pose = np.array(check_reals("", "mount", mount, 3))
    with reader_type([path]) as reader:
        scans = _connections(reader, path, topic, LASER_SCAN_TYPE)
        topics = {c.topic for c in reader.connections}
        if pose_source == "auto":
            pose_source = (
                "tf" if "/tf" in topics else "odometry" if odometry_topic in topics else "none"
            )
        buffer = TransformBuffer(max_gap)
        base_frame = None
        if pose_source == "tf":
            _read_tf(reader, buffer)
        elif pose_source == "odometry":
            _connections(reader, path, odometry_topic, ODOMETRY_TYPE)
            base_frame = _read_odometry(reader, buffer, odometry_topic)
        for connection, receive_ns, raw in reader.messages(connections=scans):
            message = reader.deserialize(raw, connection.msgtype)
            stamp = _stamp(message.header.stamp) or receive_ns * 1e-9
            frame = message.header.frame_id.lstrip("/") or "laser"
            pose = None
            if pose_source == "tf":
                pose = buffer.lookup(world_frame, frame, stamp)
            elif base_frame is not None:
                base = buffer.lookup(world_frame, base_frame, stamp)
                pose = None if base is None else compose(base, mount_pose)
            yield RecordedScan(stamp=stamp, frame_id=frame, scan=_scan(message), pose=pose)


def _connections(reader: Any, path: Path, topic: str, msgtype: str) -> list[Any]:
    connections = [c for c in reader.connections if c.topic == topic]
    if not connections:
        topics = sorted({c.topic for c in reader.connections})
        raise ValueError(f"topic {topic!r} not in {path}; it has {topics}")
    wrong = {c.msgtype for c in connections} - {msgtype}
    if wrong:
        raise ValueError(f"topic {topic!r} carries {sorted(wrong)}, not {msgtype}")
    return connections


def _stamp(stamp: Any) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _scan(message: Any) -> LaserScan:
    return LaserScan(
        angle_min=float(message.angle_min),
        angle_increment=float(message.angle_increment),
        range_min=float(message.range_min),
        range_max=float(message.range_max),
        ranges=message.ranges,
    )


def _planar(translation: Any, rotation: Any) -> np.ndarray:
    yaw = quaternion_yaw(rotation.x, rotation.y, rotation.z, rotation.w)
    return np.array([translation.x, translation.y, yaw])


def _read_tf(reader: Any, buffer: TransformBuffer) -> None:
    connections = [c for c in reader.connections if c.topic in TF_TOPICS and c.msgtype == TF_TYPE]
    for connection, _, raw in reader.messages(connections=connections):
        message = reader.deserialize(raw, connection.msgtype)
        static = connection.topic == "/tf_static"
        for item in message.transforms:
            transform = item.transform
            buffer.add(
                item.header.frame_id,
                item.child_frame_id,
                _stamp(item.header.stamp),
                _planar(transform.translation, transform.rotation),
                static,
            )


def _read_odometry(reader: Any, buffer: TransformBuffer, topic: str) -> str:
    """Put the odometry into ``buffer``; return the base frame (its ``child_frame_id``)."""
    connections = [c for c in reader.connections if c.topic == topic]
    base_frames: set[str] = set()
    for connection, receive_ns, raw in reader.messages(connections=connections):
        message = reader.deserialize(raw, connection.msgtype)
        pose = message.pose.pose
        child = message.child_frame_id.lstrip("/") or "base_link"
        base_frames.add(child)
        buffer.add(
            message.header.frame_id or "odom",
            child,
            _stamp(message.header.stamp) or receive_ns * 1e-9,
            _planar(pose.position, pose.orientation),
            False,
        )
    if len(base_frames) != 1:
        raise ValueError(
            f"odometry topic {topic!r} must name one child frame, got {sorted(base_frames)}"
        )
    return base_frames.pop()
