"""Subscriptions that keep each topic's latest message as a `freshness.Stream`, and pose publishers.

Callbacks only store what arrives (a camera frame is decoded when the robot reads it), so that the
spinning thread keeps up with six cameras. Kinematics are read BEST_EFFORT (a reliable publisher, as the
dVRK's bridge is, serves such a reader): only the latest pose counts, and a reliable reader holds every
newer pose back until a lost one is sent again, which on a loaded machine stalls a 100 Hz stream for
tens of milliseconds. Camera frames are read RELIABLE with a deep queue (a BEST_EFFORT or shallow one
drops frames on a loaded machine). Publishers are RELIABLE.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CompressedImage, Image, JointState, Joy

from lerobot_robot_dvrk.freshness import Stream
from lerobot_robot_dvrk.ros.messages import POSE_TYPES, joints_of, pose_message, pose_of, stamp_ns
from lerobot_robot_dvrk.ros.session import RosSession

KINDS = ("pose", "joints", "image", "compressed_image", "joy")


def qos(depth: int, reliable: bool = True) -> QoSProfile:
    reliability = ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST, reliability=reliability)


KINEMATICS_QOS_DEPTH = 10
IMAGE_QOS_DEPTH = 50


def latest_qos() -> QoSProfile:
    """Kinematics readers: the latest sample, no waiting for a lost one."""
    return qos(KINEMATICS_QOS_DEPTH, reliable=False)


@dataclass(frozen=True)
class Topic:
    """One subscription: `name` is how errors call it, `kind` what it carries."""

    name: str
    topic: str
    kind: str
    pose_message: str = "PoseStamped"

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown topic kind {self.kind!r}: one of {KINDS}")


class TopicReader:
    """Subscribes to `topics` on `session`'s node; `streams[name]` holds each one's latest sample."""

    def __init__(self, session: RosSession, topics: list[Topic]):
        self.session = session
        self.topics = {t.name: t for t in topics}
        self.streams: dict[str, Stream] = {
            t.name: Stream(f"{t.name} ({t.topic})", unit="frame" if t.kind.endswith("image") else "data")
            for t in topics
        }
        self._subscriptions = [self._subscribe(t) for t in topics]

    def _subscribe(self, topic: Topic):
        stream = self.streams[topic.name]
        node = self.session.node
        if topic.kind == "pose":
            return node.create_subscription(
                POSE_TYPES[topic.pose_message],
                topic.topic,
                lambda m: stream.update(pose_of(m), stamp_ns(m.header)),
                latest_qos(),
            )
        if topic.kind == "joints":
            return node.create_subscription(
                JointState,
                topic.topic,
                lambda m: stream.update(joints_of(m), stamp_ns(m.header)),
                latest_qos(),
            )
        if topic.kind == "joy":
            return node.create_subscription(
                Joy,
                topic.topic,
                lambda m: stream.update(np.asarray(m.buttons, dtype=np.int64), stamp_ns(m.header)),
                qos(KINEMATICS_QOS_DEPTH),
            )
        message_type = CompressedImage if topic.kind == "compressed_image" else Image
        return node.create_subscription(
            message_type, topic.topic, lambda m: stream.update(m, stamp_ns(m.header)), qos(IMAGE_QOS_DEPTH)
        )

    def missing(self, timeout_s: float) -> list[str]:
        """The topics that sent nothing within `timeout_s` (waited for together)."""
        import time

        deadline = time.monotonic() + timeout_s
        return [
            stream.name
            for stream in self.streams.values()
            if not stream.wait_first(max(0.0, deadline - time.monotonic()))
        ]


def pose_publisher(session: RosSession, topic: str, frame_id: str = "") -> Callable[[np.ndarray, int], None]:
    """A function publishing a pose on `topic` as a PoseStamped, stamped as given (ns of the node's clock)."""
    publisher = session.node.create_publisher(PoseStamped, topic, qos(KINEMATICS_QOS_DEPTH))

    def publish(pose: np.ndarray, stamp_ns: int) -> None:
        publisher.publish(pose_message(pose, stamp_ns, frame_id))

    publish.publisher = publisher  # type: ignore[attr-defined]
    return publish
