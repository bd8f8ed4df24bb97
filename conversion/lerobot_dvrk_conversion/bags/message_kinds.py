"""What a message type holds, told from its definition, and the numbers the converter takes from it.

Types are recognised by their fields, not their names, so a lab's own type works as long as it is
well-formed: a pose is `geometry_msgs/Pose` or a type with a `pose` field of that type (PoseStamped);
a transform is `geometry_msgs/Transform` or a type with a `transform` field (TransformStamped, what
dVRK 2.0-2.1 published); joints are a type with a float64 `position` sequence (JointState); an image
has `height`, `width`, `encoding`, `step` and `data` (Image); a compressed image `format` and `data`
(CompressedImage). A type with a `std_msgs/Header` field `header` is stamped by it, any other by the
time the bag received it.
"""

from __future__ import annotations

from enum import StrEnum

import numpy as np

POSE = "geometry_msgs/msg/Pose"
TRANSFORM = "geometry_msgs/msg/Transform"
HEADER = "std_msgs/msg/Header"


class Kind(StrEnum):
    POSE = "pose"
    TRANSFORM = "transform"
    JOINTS = "joints"
    IMAGE = "image"
    COMPRESSED = "compressed image"


POSE_KINDS = (Kind.POSE, Kind.TRANSFORM)
IMAGE_KINDS = (Kind.IMAGE, Kind.COMPRESSED)

EXPECTED = {
    "pose": "geometry_msgs/PoseStamped, TransformStamped, or a type with a pose or transform field",
    "joints": "sensor_msgs/JointState, or a type with a float64 position sequence",
    "image": "sensor_msgs/Image or CompressedImage",
}


def _fields(fielddefs: dict, msgtype: str) -> dict[str, tuple]:
    return dict(fielddefs[msgtype][1])


def _is_name(desc: tuple, typename: str) -> bool:
    return desc[0].name == "NAME" and desc[1] == typename


def kind_of(fielddefs: dict, msgtype: str) -> Kind | None:
    """The kind of `msgtype` (whose definition must be in `fielddefs`), None for anything else."""
    if msgtype == POSE:
        return Kind.POSE
    if msgtype == TRANSFORM:
        return Kind.TRANSFORM
    fields = _fields(fielddefs, msgtype)
    if "pose" in fields and _is_name(fields["pose"], POSE):
        return Kind.POSE
    if "transform" in fields and _is_name(fields["transform"], TRANSFORM):
        return Kind.TRANSFORM
    if {"height", "width", "encoding", "step", "data"} <= set(fields):
        return Kind.IMAGE
    if {"format", "data"} <= set(fields):
        return Kind.COMPRESSED
    position = fields.get("position")
    if position is not None and position[0].name in ("SEQUENCE", "ARRAY"):
        element = position[1][0]
        if element[0].name == "BASE" and element[1][0] in ("float64", "float32"):
            return Kind.JOINTS
    return None


def has_header(fielddefs: dict, msgtype: str) -> bool:
    if msgtype in (POSE, TRANSFORM):
        return False
    header = _fields(fielddefs, msgtype).get("header")
    return header is not None and _is_name(header, HEADER)


def header_stamp_ns(message) -> int:
    stamp = message.header.stamp
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def pose_vector(message, kind: Kind) -> tuple[float, ...]:
    """[x, y, z, qx, qy, qz, qw] as recorded (geometry_msgs already orders quaternions x, y, z, w)."""
    if kind is Kind.POSE:
        pose = message if not hasattr(message, "pose") else message.pose
        p, q = pose.position, pose.orientation
    else:
        transform = message if not hasattr(message, "transform") else message.transform
        p, q = transform.translation, transform.rotation
    return (p.x, p.y, p.z, q.x, q.y, q.z, q.w)


def joint_positions(message) -> np.ndarray:
    return np.asarray(message.position, dtype=np.float64)
