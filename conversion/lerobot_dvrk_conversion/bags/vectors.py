"""A bag episode's vectors: every feature of `bag_features` at every frame of its timeline.

As in the release (docs/dataset.md): `observation.state` is arm 2's measured pose at t, `action` its
command for t+1 (the servo_cp in force at t+1 where recorded, else the setpoint in force at t+1),
`observation.arm2.setpoint` the setpoint_cp in force at t; arm 1 likewise, its command for t+1 under
`command.arm1.pose`. The dVRK reports its setpoint, so `observation.setpoint_valid` is 1 on every frame.
Quaternions follow the release's sign rules: measured poses qw >= 0 at the first frame, then continuous;
setpoints and commands the sign nearer the measured pose at the same frame. Pose matrices are computed
from the (unit) quaternions.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from lerobot_dvrk.core.geometry import align_signs, make_continuous
from lerobot_dvrk.core.schema import (
    ACTION,
    ARM1_POSE,
    ARM1_SETPOINT,
    NOT_A_TRIAL,
    RELEASE_ONLY,
    SETPOINT,
    SETPOINT_VALID,
    SOURCE_TRIAL,
    STATE,
)
from lerobot_dvrk_conversion.bags.features import DatasetStreams, bag_features
from lerobot_dvrk_conversion.bags.streams import Series
from lerobot_dvrk_conversion.bags.timeline import Read, Timeline


def command_stream(arm: str, streams: DatasetStreams) -> str:
    """The stream whose value at t+1 is the arm's command for t+1."""
    return f"{arm}.servo_cp" if streams.servo[arm] else f"{arm}.setpoint_cp"


def timeline_reads(streams: DatasetStreams) -> list[Read]:
    """Every read the episode's vectors and frames make, observations at t and commands at t+1."""
    reads = [Read(f"camera.{camera}") for camera in streams.cameras]
    for arm in streams.arms:
        reads += [
            Read(f"{arm}.measured_cp"),
            Read(f"{arm}.setpoint_cp"),
            Read(command_stream(arm, streams), 1),
        ]
        if streams.joints[arm]:
            reads.append(Read(f"{arm}.measured_js"))
    return reads


def _continuous(poses: np.ndarray) -> np.ndarray:
    return np.concatenate([poses[:, :3], make_continuous(poses[:, 3:])], axis=1)


def _matrix_rows(poses: np.ndarray) -> np.ndarray:
    """(N, 7) poses -> (N, 12): rotation row-major, then translation (schema.MATRIX_NAMES)."""
    rotations = Rotation.from_quat(poses[:, 3:]).as_matrix()
    return np.concatenate([rotations.reshape(-1, 9), poses[:, :3]], axis=1)


def bag_vectors(
    series: dict[str, Series], timeline: Timeline, streams: DatasetStreams
) -> dict[str, np.ndarray]:
    """Feature key -> (N, dim) array of the feature's dtype, in `bag_features` order."""
    n = timeline.num_frames

    def held(stream: str, ahead: int = 0) -> np.ndarray:
        return series[stream].values[timeline.held[Read(stream, ahead)]]

    vectors: dict[str, np.ndarray] = {}
    for arm in streams.arms:
        pose = _continuous(held(f"{arm}.measured_cp"))
        setpoint = align_signs(held(f"{arm}.setpoint_cp"), pose)
        command = align_signs(held(command_stream(arm, streams), 1), pose)
        joints = held(f"{arm}.measured_js") if streams.joints[arm] else np.zeros((n, 6))
        keys = (STATE, SETPOINT, ACTION) if arm == "arm2" else (ARM1_POSE, ARM1_SETPOINT, "command.arm1.pose")
        vectors.update(dict(zip(keys, (pose, setpoint, command), strict=True)))
        vectors[f"observation.{arm}.joints"] = joints
        vectors[f"observation.{arm}.pose_matrix"] = _matrix_rows(pose)
        vectors[f"command.{arm}.pose_matrix"] = _matrix_rows(command)
    vectors[SETPOINT_VALID] = np.ones((n, 1))
    vectors[SOURCE_TRIAL] = np.full((n, 1), NOT_A_TRIAL)
    features = bag_features(streams)
    for key in RELEASE_ONLY:
        vectors[key] = np.zeros((n, *features[key]["shape"]))
    return {key: vectors[key].astype(ft["dtype"]) for key, ft in features.items() if ft["dtype"] != "video"}
