"""Bags written with rosbags (ROS 1 .bag, ROS 2 sqlite3 and mcap) from synthetic d-lfd trials, and the
streams they hold, so that a test can say what was last known at any time.

`trial_streams` turns a trial into what a dVRK would have published while it was recorded: kinematics
at `kinematics_hz` (a multiple of 25: between two samples of the trial, positions are interpolated
linearly and orientations spherically), cameras at 25 Hz (camera frame k = the trial's frame of sample
k), every header stamp jittered, received by the bag a little later. The measured pose of sample k is
stamped `lead_s` before the sample's time, its command for k+1 `delay_s` after it, the cameras around
it; at 25 Hz with small jitter each grid frame of a conversion is then exactly one sample of the trial.
Quaternions are published with random signs (ROS promises none).
"""

from __future__ import annotations

import io
import sqlite3
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from PIL import Image
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Ros2Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from scipy.spatial.transform import Rotation, Slerp

from lerobot_dvrk.core.geometry import matrices_to_poses
from lerobot_dvrk.core.schema import CAMERAS, FPS
from lerobot_dvrk_conversion.raw_layout import read_start_offsets
from lerobot_dvrk_conversion.robot_log import read_robot_log
from lerobot_dvrk_conversion.sync import sample_frame_indices
from lerobot_dvrk_conversion.video_io import count_frames, iter_frames

FORMATS = ("ros1", "sqlite3", "mcap")
COMPRESSED = {"ros1": False, "sqlite3": False, "mcap": True}
"""The tests' folders of each format: the mcap bags hold JPEG images (CompressedImage), the others raw
ones (Image)."""
TRIALS = (1, 2)
"""The synthetic trials the tests record, one bag each."""
REPO = "local/dvrk_bags"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
TRANSFORM_STAMPED = "geometry_msgs/msg/TransformStamped"
JOINT_STATE = "sensor_msgs/msg/JointState"
IMAGE = "sensor_msgs/msg/Image"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
NS = 1_000_000_000
START_NS = 1_700_000_000 * NS


@dataclass
class Stream:
    """What one topic of a bag holds: header stamps, receive times and values, message by message."""

    topic: str
    msgtype: str
    stamps_ns: np.ndarray
    receive_ns: np.ndarray
    values: np.ndarray | list
    """(n, 7) poses [x, y, z, qx, qy, qz, qw]; (n, k) joint positions; a list of (H, W, 3) RGB images."""
    frame_id: str = "base"

    def __len__(self) -> int:
        return len(self.stamps_ns)


def bag_path(folder: Path, name: str, fmt: str) -> Path:
    """Where a bag of `fmt` named `name` goes: a .bag file for ROS 1, a bag folder for ROS 2."""
    return folder / (f"{name}.bag" if fmt == "ros1" else name)


def write_bag(
    path: Path, fmt: str, streams: list[Stream], custom_types: dict[str, str] | None = None
) -> Path:
    """Write `streams` into a new bag of `fmt` ("ros1", "sqlite3", "mcap"), in receive order.
    `custom_types`: type name -> .msg definition of types beyond the standard ones (a lab's pose type
    with a header and a pose field)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    store = get_typestore(Stores.ROS1_NOETIC if fmt == "ros1" else Stores.ROS2_HUMBLE)
    for name, definition in (custom_types or {}).items():
        store.register(get_types_from_msg(definition, name))
    if fmt == "ros1":
        writer = Ros1Writer(path)
        serialize = store.serialize_ros1
    else:
        plugin = StoragePlugin.MCAP if fmt == "mcap" else StoragePlugin.SQLITE3
        writer = Ros2Writer(path, version=9, storage_plugin=plugin)
        serialize = store.serialize_cdr
    writer.open()
    connections = [writer.add_connection(s.topic, s.msgtype, typestore=store) for s in streams]
    order = sorted(
        ((int(s.receive_ns[i]), n, i) for n, s in enumerate(streams) for i in range(len(s))),
        key=lambda item: item[0],
    )
    for received, n, i in order:
        message = build_message(store, streams[n], i, fmt == "ros1")
        writer.write(connections[n], received, serialize(message, streams[n].msgtype))
    writer.close()
    return path


def build_message(store, stream: Stream, i: int, ros1: bool):
    types = store.types
    stamp_ns = int(stream.stamps_ns[i])
    time = types["builtin_interfaces/msg/Time"](sec=stamp_ns // NS, nanosec=stamp_ns % NS)
    header_fields = {"stamp": time, "frame_id": stream.frame_id}
    header = types["std_msgs/msg/Header"](**({"seq": i} if ros1 else {}), **header_fields)
    if stream.msgtype in (POSE_STAMPED, TRANSFORM_STAMPED, "geometry_msgs/msg/Pose"):
        x, y, z, qx, qy, qz, qw = (float(v) for v in stream.values[i])
        quaternion = types["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw)
        if stream.msgtype == TRANSFORM_STAMPED:
            transform = types["geometry_msgs/msg/Transform"](
                translation=types["geometry_msgs/msg/Vector3"](x=x, y=y, z=z), rotation=quaternion
            )
            return types[TRANSFORM_STAMPED](header=header, child_frame_id="tool", transform=transform)
        pose = types["geometry_msgs/msg/Pose"](
            position=types["geometry_msgs/msg/Point"](x=x, y=y, z=z), orientation=quaternion
        )
        return (
            pose
            if stream.msgtype == "geometry_msgs/msg/Pose"
            else types[POSE_STAMPED](header=header, pose=pose)
        )
    if stream.msgtype not in (JOINT_STATE, IMAGE, COMPRESSED_IMAGE):  # a custom pose type: header, pose
        x, y, z, qx, qy, qz, qw = (float(v) for v in stream.values[i])
        pose = types["geometry_msgs/msg/Pose"](
            position=types["geometry_msgs/msg/Point"](x=x, y=y, z=z),
            orientation=types["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
        )
        return types[stream.msgtype](header=header, pose=pose)
    if stream.msgtype == JOINT_STATE:
        position = np.asarray(stream.values[i], dtype=np.float64)
        empty = np.zeros(0, dtype=np.float64)
        names = [f"joint_{j}" for j in range(len(position))]
        return types[JOINT_STATE](header=header, name=names, position=position, velocity=empty, effort=empty)
    image = np.ascontiguousarray(stream.values[i], dtype=np.uint8)
    if stream.msgtype == IMAGE:
        height, width = image.shape[:2]
        return types[IMAGE](
            header=header,
            height=height,
            width=width,
            encoding="rgb8",
            is_bigendian=0,
            step=width * 3,
            data=image.reshape(-1),
        )
    return types[COMPRESSED_IMAGE](header=header, format="jpeg", data=np.frombuffer(jpeg(image), np.uint8))


def jpeg(image: np.ndarray, quality: int = 95) -> bytes:
    out = io.BytesIO()
    Image.fromarray(image).save(out, format="JPEG", quality=quality)
    return out.getvalue()


# --- a synthetic trial as the topics of a dVRK -------------------------------------------------------


CRTK_TOPICS = {
    **{
        f"{arm}.{q}": f"/{psm}/{q}"
        for arm, psm in (("arm2", "PSM2"), ("arm1", "PSM1"))
        for q in ("measured_cp", "setpoint_cp", "servo_cp", "measured_js")
    },
    **{f"camera.{c}": f"/{c.split('_')[0]}/{c.split('_')[1]}/image_raw" for c in CAMERAS},
}
"""Stream -> topic as the converter's default (dvrk2) topic map names them."""


@dataclass
class TrialRecording:
    """A trial as published: stream name (topic map's) -> Stream, and the trial it came from."""

    trial: int
    samples: int
    streams: dict[str, Stream] = field(default_factory=dict)

    def bag_streams(self) -> list[Stream]:
        return list(self.streams.values())


def trial_frames(raw: Path, trial: int, camera: str) -> list[np.ndarray]:
    """The trial's frame of every sample (the d-lfd sync rule), RGB."""
    video = raw / str(trial) / f"{camera}.mp4"
    n = read_robot_log(raw / str(trial) / "Data.mat", trial).num_samples
    index = sample_frame_indices(n, count_frames(video), read_start_offsets(raw)[trial])
    decoded = list(iter_frames(video))
    return [decoded[i] for i in index]


def _interpolated(poses: np.ndarray, sub: int) -> np.ndarray:
    """(N, 7) samples -> (sub * (N - 1) + 1, 7): positions linear, orientations slerped between samples."""
    n = len(poses)
    fine = np.arange(sub * (n - 1) + 1) / sub
    positions = np.stack([np.interp(fine, np.arange(n), poses[:, j]) for j in range(3)], axis=1)
    rotations = Slerp(np.arange(n), Rotation.from_quat(poses[:, 3:]))(fine).as_quat()
    return np.concatenate([positions, rotations], axis=1)


def _interpolated_joints(joints: np.ndarray, sub: int) -> np.ndarray:
    n = len(joints)
    fine = np.arange(sub * (n - 1) + 1) / sub
    return np.stack([np.interp(fine, np.arange(n), joints[:, j]) for j in range(joints.shape[1])], axis=1)


def trial_recording(
    raw: Path,
    trial: int,
    *,
    seed: int = 0,
    kinematics_hz: int = 100,
    cameras: tuple[str, ...] = CAMERAS,
    arm1: bool = True,
    servo: bool = True,
    joints: bool = True,
    compressed: bool = False,
    jitter_s: float = 0.002,
    camera_phase_s: float = 0.012,
    lead_s: float = 0.005,
    delay_s: float = 0.005,
    topics: dict[str, str] | None = None,
    pose_type: str = POSE_STAMPED,
) -> TrialRecording:
    """The topics a dVRK would have published while recording `trial` (see the module docstring).

    Camera `cameras[0]` (the reference) is stamped at each sample's time, the others up to
    `camera_phase_s` later; every stamp gets uniform jitter of +-`jitter_s`.
    """
    if kinematics_hz % FPS:
        raise ValueError(f"kinematics_hz must be a multiple of {FPS}")
    rng = np.random.default_rng([seed, trial])
    topics = {**CRTK_TOPICS, **(topics or {})}
    log = read_robot_log(raw / str(trial) / "Data.mat", trial)
    f = log.fields
    n = log.num_samples
    sub = kinematics_hz // FPS
    sample_ns = START_NS + np.arange(n, dtype=np.int64) * (NS // FPS)
    fine_ns = START_NS + np.arange(sub * (n - 1) + 1, dtype=np.int64) * (NS // kinematics_hz)
    recording = TrialRecording(trial, n)

    def add(stream: str, msgtype: str, base_ns: np.ndarray, offset_s: float, values) -> None:
        jitter = rng.uniform(-jitter_s, jitter_s, len(base_ns))
        stamps = base_ns + np.round((offset_s + jitter) * NS).astype(np.int64)
        receive = stamps + np.round(rng.uniform(0.2e-3, 2e-3, len(base_ns)) * NS).astype(np.int64)
        recording.streams[stream] = Stream(topics[stream], msgtype, stamps, receive, values)

    arms = {"arm2": ("d", "f", "b"), "arm1": ("c", "e", "a")} if arm1 else {"arm2": ("d", "f", "b")}
    for arm, (measured, command, joint) in arms.items():
        pose = matrices_to_poses(f[measured])
        commanded = matrices_to_poses(f[command])
        setpoint = np.concatenate([pose[:1], commanded[:-1]])  # in force at k: the command issued at k-1
        add(f"{arm}.measured_cp", pose_type, fine_ns, -lead_s, _random_signs(_interpolated(pose, sub), rng))
        add(
            f"{arm}.setpoint_cp",
            pose_type,
            fine_ns,
            -lead_s,
            _random_signs(_interpolated(setpoint, sub), rng),
        )
        if servo:
            add(
                f"{arm}.servo_cp",
                pose_type,
                fine_ns,
                delay_s,
                _random_signs(_interpolated(commanded, sub), rng),
            )
        if joints:
            add(
                f"{arm}.measured_js",
                JOINT_STATE,
                fine_ns,
                -lead_s,
                _interpolated_joints(f[joint][:, :, 0], sub),
            )
    for i, camera in enumerate(cameras):
        phase = 0.0 if i == 0 else float(rng.uniform(0, camera_phase_s))
        add(
            f"camera.{camera}",
            COMPRESSED_IMAGE if compressed else IMAGE,
            sample_ns,
            phase,
            [mark(image, k) for k, image in enumerate(trial_frames(raw, trial, camera))],
        )
    return recording


def _random_signs(poses: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    out = poses.copy()
    out[rng.random(len(out)) < 0.5, 3:] *= -1
    return out


def with_stream(recording: TrialRecording, stream: str, **changes) -> TrialRecording:
    """A copy of `recording` with one stream's fields replaced (or the stream removed: `drop=True`)."""
    streams = dict(recording.streams)
    if changes.pop("drop", False):
        del streams[stream]
    else:
        streams[stream] = replace(streams[stream], **changes)
    return TrialRecording(recording.trial, recording.samples, streams)


CODE_BITS = 10
CODE_BLOCK = 8
"""Each camera image carries its message index as a row of black/white 8x8 blocks at its top left, so
that a decoded frame says which message it shows."""


def mark(image: np.ndarray, index: int) -> np.ndarray:
    out = image.copy()
    for bit in range(CODE_BITS):
        on = (index >> bit) & 1
        out[:CODE_BLOCK, bit * CODE_BLOCK : (bit + 1) * CODE_BLOCK] = 255 if on else 0
    return out


def read_mark(image: np.ndarray) -> int:
    """The message index `mark` drew into an image (after lossy coding: each block's mean)."""
    index = 0
    for bit in range(CODE_BITS):
        block = image[1 : CODE_BLOCK - 1, bit * CODE_BLOCK + 1 : (bit + 1) * CODE_BLOCK - 1]
        index |= int(block.mean() > 127) << bit
    return index


def strip_definitions(bag: Path) -> None:
    """Make a ROS 2 sqlite3 bag like those written before schema 4: no message definitions inside."""
    (db3,) = bag.glob("*.db3")
    with sqlite3.connect(db3) as db:
        db.execute("DROP TABLE message_definitions")
        db.execute("UPDATE schema SET schema_version = 3")
    db.close()


def truncate(path: Path, keep: float = 0.5) -> None:
    """Cut a bag file (or a ROS 2 bag folder's storage file) to a share of its bytes."""
    files = [path] if path.is_file() else [p for p in path.iterdir() if p.suffix in (".db3", ".mcap")]
    for file in files:
        data = file.read_bytes()
        file.write_bytes(data[: int(len(data) * keep)])


def last_known(stamps_ns: np.ndarray, at_ns: int) -> int:
    """The index of the last message stamped at or before `at_ns`, by a linear scan (-1: none yet)."""
    known = [i for i, stamp in enumerate(stamps_ns) if stamp <= at_ns]
    return known[-1] if known else -1
