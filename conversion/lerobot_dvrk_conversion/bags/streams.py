"""One mapped topic of a bag read into a time series: its stamps, its numbers, and every check on them.

Stamps: a message's header stamp where its type has a header, else the time the bag received it. CRTK
marks invalid data with a zero stamp: such messages are dropped (and counted), and a topic whose every
stamp is zero is not stamped by its publisher, so it falls back to the bag's receive times. Which clock
each topic used is recorded. Within a topic the stamps must not go backwards in the bag's order.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lerobot_dvrk.core.geometry import ROTATION_TOLERANCE
from lerobot_dvrk.core.schema import JOINT_NAMES
from lerobot_dvrk_conversion.bags.bag_reader import connections_of
from lerobot_dvrk_conversion.bags.errors import BagError, describe_error
from lerobot_dvrk_conversion.bags.images import ImageProblem, image_size
from lerobot_dvrk_conversion.bags.message_kinds import (
    EXPECTED,
    IMAGE_KINDS,
    POSE_KINDS,
    Kind,
    has_header,
    header_stamp_ns,
    joint_positions,
    kind_of,
    pose_vector,
)

HEADER_CLOCK = "header"
RECEIVE_CLOCK = "receive"


@dataclass(frozen=True)
class Series:
    """The valid messages of one topic, in the bag's order."""

    topic: str
    msgtype: str
    kind: Kind
    clock: str
    """HEADER_CLOCK or RECEIVE_CLOCK: where `stamps_ns` come from."""
    stamps_ns: np.ndarray
    """(n,) int64, non-decreasing."""
    positions: np.ndarray
    """(n,) int64: each message's place among all messages of the topic, as the bag yields them."""
    values: np.ndarray | None
    """(n, 7) poses [x, y, z, qx, qy, qz, qw], unit quaternions; (n, 6) joints; None for images."""
    dropped: int = 0
    """Messages with a zero header stamp (CRTK: invalid data), left out."""
    frame_size: tuple[int, int] | None = None
    """(width, height) of every image of a camera topic."""

    def __len__(self) -> int:
        return len(self.stamps_ns)


def expected_kinds(stream: str) -> tuple[str, tuple[Kind, ...]]:
    """What a stream must hold: ("pose", kinds), ("joints", ...), ("image", ...)."""
    if stream.startswith("camera."):
        return "image", IMAGE_KINDS
    if stream.endswith("_js"):
        return "joints", (Kind.JOINTS,)
    return "pose", POSE_KINDS


def read_streams(reader, bag: Path, topics: dict[str, str]) -> dict[str, Series]:
    """Every message of the mapped topics (stream -> topic, all present in the bag), read in one pass
    over the bag and checked as each stream needs it. A topic's messages come in the same order as
    when it is read alone (what a camera's frame source does): every reader rosbags has keeps the
    bag's order of one topic's messages whatever else is read along."""
    collectors: dict[str, _Collector] = {}
    for stream, topic in topics.items():
        if topic not in collectors:
            collectors[topic] = _Collector(reader, bag, topic)
        collectors[topic].check_kind(stream)
    connections = [c for topic in collectors for c in connections_of(reader, topic)]
    read = 0
    try:
        for connection, received, raw in reader.messages(connections):
            collectors[connection.topic].add(reader.deserialize(raw, connection.msgtype), received)
            read += 1
    except (BagError, KeyboardInterrupt):
        raise
    except Exception as err:  # a truncated or damaged bag fails inside rosbags in many ways
        raise BagError(
            bag, None, f"cannot be read after {read} message(s) ({describe_error(err, bag)})"
        ) from err
    return {stream: collectors[topic].series() for stream, topic in topics.items()}


class _Collector:
    """One topic's messages as they are read, then checked into its Series."""

    def __init__(self, reader, bag: Path, topic: str):
        connections = connections_of(reader, topic)
        self.bag, self.topic, self.msgtype = bag, topic, connections[0].msgtype
        if any(c.msgtype != self.msgtype for c in connections):
            others = sorted({c.msgtype for c in connections})
            raise BagError(bag, topic, f"recorded with several types {others}")
        fielddefs = reader.typestore.fielddefs
        self.kind = kind_of(fielddefs, self.msgtype)
        self.stamped = has_header(fielddefs, self.msgtype)
        self.header: list[int] = []
        self.receive: list[int] = []
        self.values: list = []
        self.sizes: list[tuple[int, int]] = []

    def check_kind(self, stream: str) -> None:
        what, kinds = expected_kinds(stream)
        if self.kind not in kinds:
            raise BagError(
                self.bag, self.topic, f"type {self.msgtype} is not {what} data: expected {EXPECTED[what]}"
            )

    def add(self, message, received: int) -> None:
        position = len(self.receive)
        self.header.append(header_stamp_ns(message) if self.stamped else 0)
        self.receive.append(received)
        if self.kind in POSE_KINDS:
            self.values.append(pose_vector(message, self.kind))
        elif self.kind is Kind.JOINTS:
            self.values.append(_six_joints(message, self.bag, self.topic, position))
        else:
            self.sizes.append(_size(message, self.kind, self.bag, self.topic, position))

    def series(self) -> Series:
        bag, topic, kind = self.bag, self.topic, self.kind
        if not self.receive:
            raise BagError(bag, topic, "no messages")
        header_ns = np.asarray(self.header, dtype=np.int64)
        receive_ns = np.asarray(self.receive, dtype=np.int64)
        clock = HEADER_CLOCK if self.stamped and header_ns.any() else RECEIVE_CLOCK
        keep = header_ns != 0 if clock == HEADER_CLOCK else np.ones(len(receive_ns), dtype=bool)
        positions = np.flatnonzero(keep)
        stamps = (header_ns if clock == HEADER_CLOCK else receive_ns)[keep]
        _check_order(stamps, positions, bag, topic, clock)
        values = None
        if kind in POSE_KINDS:
            values = _unit_poses(np.asarray(self.values, dtype=np.float64)[keep], positions, bag, topic)
        elif kind is Kind.JOINTS:
            values = np.asarray(self.values, dtype=np.float64)[keep]
            _check_finite(values, positions, bag, topic)
        return Series(
            topic=topic,
            msgtype=self.msgtype,
            kind=kind,
            clock=clock,
            stamps_ns=stamps,
            positions=positions,
            values=values,
            dropped=int((~keep).sum()),
            frame_size=_one_size(self.sizes, keep, bag, topic) if self.sizes else None,
        )


def _six_joints(message, bag: Path, topic: str, position: int) -> np.ndarray:
    joints = joint_positions(message)
    if len(joints) < len(JOINT_NAMES):
        raise BagError(
            bag, topic, f"message {position}: {len(joints)} joint positions, a PSM has {len(JOINT_NAMES)}"
        )
    return joints[: len(JOINT_NAMES)]  # dVRK 1.x appended the jaw to the six joints


def _size(message, kind: Kind, bag: Path, topic: str, position: int) -> tuple[int, int]:
    try:
        return image_size(message, kind)
    except ImageProblem as err:
        raise BagError(bag, topic, f"message {position}: {err}") from err


def _one_size(sizes: list[tuple[int, int]], keep: np.ndarray, bag: Path, topic: str) -> tuple[int, int]:
    kept = [s for s, k in zip(sizes, keep, strict=True) if k]
    first = kept[0] if kept else sizes[0]
    for position, (size, k) in enumerate(zip(sizes, keep, strict=True)):
        if k and size != first:
            raise BagError(
                bag,
                topic,
                f"message {position} is {size[0]}x{size[1]} where the camera's first image is "
                f"{first[0]}x{first[1]}",
            )
    return first


def _check_order(stamps: np.ndarray, positions: np.ndarray, bag: Path, topic: str, clock: str) -> None:
    steps = np.diff(stamps)
    if (steps < 0).any():
        i = int(np.argmax(steps < 0))
        raise BagError(
            bag,
            topic,
            f"{clock} stamps go backwards: message {positions[i + 1]} is {-steps[i] / 1e9:.6f} s earlier "
            f"than message {positions[i]}",
        )


def _check_finite(values: np.ndarray, positions: np.ndarray, bag: Path, topic: str) -> None:
    finite = np.isfinite(values).all(axis=1)
    if not finite.all():
        raise BagError(bag, topic, f"message {positions[int(np.argmin(finite))]}: NaN or infinite value")


def _unit_poses(poses: np.ndarray, positions: np.ndarray, bag: Path, topic: str) -> np.ndarray:
    """Poses with their quaternion normalised; a quaternion that is not a rotation is an error."""
    _check_finite(poses, positions, bag, topic)
    norms = np.linalg.norm(poses[:, 3:], axis=1)
    bad = np.abs(norms - 1.0) > ROTATION_TOLERANCE
    if bad.any():
        i = int(np.argmax(bad))
        raise BagError(
            bag, topic, f"message {positions[i]}: quaternion of norm {norms[i]:.4g} is not a rotation"
        )
    out = poses.copy()
    out[:, 3:] /= norms[:, None]
    return out
