"""Poses as the dataset writes them: [x, y, z (m), qx, qy, qz, qw], a unit quaternion scalar last.

Small numpy helpers for what the robot does to a pose before sending it: normalise its quaternion,
pick the sign nearer a reference, measure and limit a rotation, interpolate between two poses.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

POSE_SIZE = 7


def as_pose(values) -> np.ndarray:
    """A float64 copy of a 7-vector pose; ValueError for any other shape."""
    pose = np.array(values, dtype=np.float64).reshape(-1)
    if pose.shape != (POSE_SIZE,):
        raise ValueError(f"a pose has {POSE_SIZE} numbers [x, y, z, qx, qy, qz, qw], got {pose.shape[0]}")
    return pose


def nearer_sign(q: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """`q` or `-q` (the same rotation), whichever is nearer `reference`."""
    return -q if float(np.dot(q, reference)) < 0.0 else q


def rotation_angle(q0: np.ndarray, q1: np.ndarray) -> float:
    """The angle (rad) of the rotation taking unit quaternion `q0` to `q1`, sign-invariant."""
    dot = min(1.0, abs(float(np.dot(q0, q1))))
    return 2.0 * float(np.arccos(dot))


def slerp(q0: np.ndarray, q1: np.ndarray, s: float) -> np.ndarray:
    """Spherical interpolation from unit `q0` (s = 0) to `q1` (s = 1) along the shorter arc."""
    q1 = nearer_sign(q1, q0)
    dot = min(1.0, float(np.dot(q0, q1)))
    if dot > 1.0 - 1e-12:
        q = q0 + s * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = np.arccos(dot)
    q = (np.sin((1.0 - s) * theta) * q0 + np.sin(s * theta) * q1) / np.sin(theta)
    return q / np.linalg.norm(q)


def interpolate(start: np.ndarray, target: np.ndarray, s: float) -> np.ndarray:
    """The pose a fraction `s` of the way from `start` to `target`: linear in position, slerp in
    rotation; exactly `start` at 0 and exactly `target` at 1."""
    if s <= 0.0:
        return start.copy()
    if s >= 1.0:
        return target.copy()
    position = start[:3] + s * (target[:3] - start[:3])
    return np.concatenate([position, nearer_sign(slerp(start[3:], target[3:], s), target[3:])])


def matrix_rows(pose: np.ndarray) -> np.ndarray:
    """The 12 numbers of the dataset's pose matrices (schema.MATRIX_NAMES): rotation row-major, then
    the translation. Works on one pose (7,) or many (T, 7)."""
    poses = np.atleast_2d(np.asarray(pose, dtype=np.float64))
    rotations = Rotation.from_quat(poses[:, 3:]).as_matrix().reshape(len(poses), 9)
    rows = np.concatenate([rotations, poses[:, :3]], axis=1)
    return rows[0] if np.ndim(pose) == 1 else rows
