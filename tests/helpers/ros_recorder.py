"""A bag recorded through rclpy, as `ros2 bag record` would: every message of some topics, serialized as
it arrived, with the time it arrived, written into an mcap bag with rosbags."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore


@dataclass
class Recorded:
    """What arrived on one topic: (receive time ns, serialized CDR bytes), in arrival order."""

    msgtype: str
    messages: list[tuple[int, bytes]] = field(default_factory=list)


class TopicRecorder:
    """Subscribes (reliable, as the dVRK and the sim publish) to `topics` (topic -> ROS 2 type name such
    as "geometry_msgs/msg/PoseStamped") on a node of `session` and keeps every message serialized."""

    def __init__(self, session, topics: dict[str, str]):
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        qos = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
        self.recorded = {topic: Recorded(msgtype) for topic, msgtype in topics.items()}
        self._lock = threading.Lock()
        self._subscriptions = [
            session.node.create_subscription(_message_class(msgtype), topic, self._keep(topic), qos, raw=True)
            for topic, msgtype in topics.items()
        ]

    def _keep(self, topic: str):
        def keep(raw: bytes) -> None:
            with self._lock:
                self.recorded[topic].messages.append((time.time_ns(), bytes(raw)))

        return keep

    def count(self, topic: str) -> int:
        with self._lock:
            return len(self.recorded[topic].messages)

    def write_mcap(self, path: Path) -> Path:
        """The messages so far as a ROS 2 mcap bag (a folder) at `path`, in receive order."""
        store = get_typestore(Stores.ROS2_HUMBLE)
        with self._lock:
            recorded = {topic: Recorded(r.msgtype, list(r.messages)) for topic, r in self.recorded.items()}
        writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.open()
        connections = {
            topic: writer.add_connection(topic, r.msgtype, typestore=store) for topic, r in recorded.items()
        }
        order = sorted((t, topic, raw) for topic, r in recorded.items() for t, raw in r.messages)
        for received, topic, raw in order:
            writer.write(connections[topic], received, raw)
        writer.close()
        return path


def _message_class(msgtype: str):
    import importlib

    package, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)
