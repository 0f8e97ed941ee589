"""Write small ROS 1 bags (scans, /tf, /tf_static, odometry) for the reader tests."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from rosbags.rosbag1 import Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

_TF_MESSAGE = "geometry_msgs/TransformStamped[] transforms"


def _typestore() -> Typestore:
    store = get_typestore(Stores.ROS1_NOETIC)
    store.register(get_types_from_msg(_TF_MESSAGE, "tf2_msgs/msg/TFMessage"))
    return store


class BagWriter:
    """Collects messages, then writes them sorted by time to a ROS 1 bag."""

    def __init__(self) -> None:
        self.store = _typestore()
        self.types = self.store.types
        self._messages: list[tuple[str, str, float, object]] = []

    def _header(self, stamp: float, frame: str) -> object:
        sec = math.floor(stamp)
        nanosec = round((stamp - sec) * 1e9)
        time = self.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)
        return self.types["std_msgs/msg/Header"](seq=0, stamp=time, frame_id=frame)

    def _quaternion(self, yaw: float) -> object:
        return self.types["geometry_msgs/msg/Quaternion"](
            x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
        )

    def scan(self, stamp: float, ranges: np.ndarray, frame: str = "laser") -> None:
        n = len(ranges)
        message = self.types["sensor_msgs/msg/LaserScan"](
            header=self._header(stamp, frame),
            angle_min=-math.pi,
            angle_max=math.pi - 2 * math.pi / n,
            angle_increment=2 * math.pi / n,
            time_increment=0.0,
            scan_time=0.1,
            range_min=0.1,
            range_max=10.0,
            ranges=np.asarray(ranges, dtype=np.float32),
            intensities=np.zeros(0, dtype=np.float32),
        )
        self._messages.append(("/scan", "sensor_msgs/msg/LaserScan", stamp, message))

    def transform(
        self, stamp: float, parent: str, child: str, pose: tuple, static: bool = False
    ) -> None:
        t = self.types
        item = t["geometry_msgs/msg/TransformStamped"](
            header=self._header(stamp, parent),
            child_frame_id=child,
            transform=t["geometry_msgs/msg/Transform"](
                translation=t["geometry_msgs/msg/Vector3"](x=pose[0], y=pose[1], z=0.0),
                rotation=self._quaternion(pose[2]),
            ),
        )
        topic = "/tf_static" if static else "/tf"
        message = t["tf2_msgs/msg/TFMessage"](transforms=[item])
        self._messages.append((topic, "tf2_msgs/msg/TFMessage", stamp, message))

    def odometry(
        self, stamp: float, pose: tuple, parent: str = "odom", child: str = "base_link"
    ) -> None:
        t = self.types
        covariance = np.zeros(36)
        message = t["nav_msgs/msg/Odometry"](
            header=self._header(stamp, parent),
            child_frame_id=child,
            pose=t["geometry_msgs/msg/PoseWithCovariance"](
                pose=t["geometry_msgs/msg/Pose"](
                    position=t["geometry_msgs/msg/Point"](x=pose[0], y=pose[1], z=0.0),
                    orientation=self._quaternion(pose[2]),
                ),
                covariance=covariance,
            ),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](
                twist=t["geometry_msgs/msg/Twist"](
                    linear=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                    angular=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                ),
                covariance=covariance,
            ),
        )
        self._messages.append(("/odom", "nav_msgs/msg/Odometry", stamp, message))

    def write(self, path: Path) -> Path:
        connections = {}
        with Writer(path) as writer:
            for topic, msgtype, stamp, message in sorted(self._messages, key=lambda m: m[2]):
                if topic not in connections:
                    connections[topic] = writer.add_connection(topic, msgtype, typestore=self.store)
                data = self.store.serialize_ros1(message, msgtype)
                writer.write(connections[topic], round(stamp * 1e9) + 1, data)
        return path
