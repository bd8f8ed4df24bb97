"""ROS messages <-> what the robot works with: 7-vector poses with their stamp, joint vectors, frames.

Poses are [x, y, z (m), qx, qy, qz, qw] (geometry_msgs' quaternion order is already x, y, z, w).
Frames become (244, 310, 3) uint8 RGB, the dataset's size, whatever size and encoding the camera sends.
"""

from __future__ import annotations

import cv2
import numpy as np
from geometry_msgs.msg import PoseStamped, TransformStamped
from sensor_msgs.msg import CompressedImage, Image, JointState

from lerobot_dvrk.core.schema import VIDEO_HEIGHT, VIDEO_WIDTH

POSE_TYPES = {"PoseStamped": PoseStamped, "TransformStamped": TransformStamped}


def stamp_ns(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def set_stamp(header, nanoseconds: int) -> None:
    header.stamp.sec, header.stamp.nanosec = divmod(int(nanoseconds), 1_000_000_000)


def pose_of(message) -> np.ndarray:
    """The pose of a PoseStamped or a TransformStamped."""
    if isinstance(message, TransformStamped):
        t, q = message.transform.translation, message.transform.rotation
    else:
        t, q = message.pose.position, message.pose.orientation
    return np.array([t.x, t.y, t.z, q.x, q.y, q.z, q.w], dtype=np.float64)


def pose_message(pose: np.ndarray, stamp: int, frame_id: str = "", kind: str = "PoseStamped"):
    """A PoseStamped (or TransformStamped) holding `pose`, stamped `stamp` ns."""
    message = POSE_TYPES[kind]()
    set_stamp(message.header, stamp)
    message.header.frame_id = frame_id
    x, y, z, qx, qy, qz, qw = (float(v) for v in pose)
    if kind == "TransformStamped":
        t, q = message.transform.translation, message.transform.rotation
    else:
        t, q = message.pose.position, message.pose.orientation
    t.x, t.y, t.z = x, y, z
    q.x, q.y, q.z, q.w = qx, qy, qz, qw
    return message


def joints_of(message: JointState) -> np.ndarray:
    return np.asarray(message.position, dtype=np.float64)


def joint_message(positions: np.ndarray, stamp: int, names: list[str]) -> JointState:
    message = JointState()
    set_stamp(message.header, stamp)
    message.name = list(names)
    message.position = [float(v) for v in positions]
    return message


_CHANNELS = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1}


def frame_of(message) -> np.ndarray:
    """A camera message as the dataset's (244, 310, 3) uint8 RGB frame (resized when it differs)."""
    if isinstance(message, CompressedImage):
        bgr = cv2.imdecode(np.frombuffer(message.data, dtype=np.uint8), cv2.IMREAD_COLOR)
        if bgr is None:
            raise ValueError(f"a CompressedImage in format {message.format!r} does not decode")
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    else:
        channels = _CHANNELS.get(message.encoding)
        if channels is None:
            raise ValueError(
                f"image encoding {message.encoding!r} not handled: use one of {sorted(_CHANNELS)}"
            )
        rows = np.frombuffer(message.data, dtype=np.uint8).reshape(message.height, message.step)
        pixels = rows[:, : message.width * channels].reshape(message.height, message.width, channels)
        if message.encoding == "rgb8":
            rgb = pixels
        elif message.encoding == "mono8":
            rgb = np.repeat(pixels, 3, axis=2)
        else:
            code = {"bgr8": cv2.COLOR_BGR2RGB, "rgba8": cv2.COLOR_RGBA2RGB, "bgra8": cv2.COLOR_BGRA2RGB}
            rgb = cv2.cvtColor(pixels, code[message.encoding])
    if rgb.shape[:2] != (VIDEO_HEIGHT, VIDEO_WIDTH):
        rgb = cv2.resize(rgb, (VIDEO_WIDTH, VIDEO_HEIGHT), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(rgb)


def image_message(frame: np.ndarray, stamp: int, frame_id: str = "") -> Image:
    """A rgb8 sensor_msgs/Image of an (H, W, 3) uint8 frame."""
    message = Image()
    set_stamp(message.header, stamp)
    message.header.frame_id = frame_id
    message.height, message.width = int(frame.shape[0]), int(frame.shape[1])
    message.encoding = "rgb8"
    message.is_bigendian = 0
    message.step = int(frame.shape[1]) * 3
    message.data = np.ascontiguousarray(frame, dtype=np.uint8).tobytes()
    return message
