"""Pose conversions shared by the converter, the policies' targets and the metrics.

Quaternions are scalar-last [qx, qy, qz, qw] throughout (scipy's order, and that of the
surgical LeRobot datasets such as Open-H).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

MM_PER_M = 1000.0

ROTATION_TOLERANCE = 1e-2
"""Largest |R^T R - I| entry and |det R - 1| accepted as a rotation. The recorded dVRK matrices are
orthonormal to far better; anything beyond 1e-2 is not a rotation but corrupt data."""


def rotation_defect(rotations: np.ndarray) -> np.ndarray:
    """Per matrix, the worst deviation from orthonormality with det +1: 0 for a perfect rotation."""
    rotations = np.asarray(rotations, dtype=np.float64)
    eye = np.eye(3)
    gram = np.einsum("...ji,...jk->...ik", rotations, rotations)
    orth = np.abs(gram - eye).max(axis=(-2, -1))
    det = np.abs(np.linalg.det(rotations) - 1.0)
    return np.maximum(orth, det)


def matrices_to_poses(transforms: np.ndarray) -> np.ndarray:
    """(T, 4, 4) homogeneous transforms -> (T, 7) [x, y, z, qx, qy, qz, qw] with continuous sign.

    The first quaternion is made qw >= 0 and every later one takes the sign closer to its
    predecessor, so that a trial's quaternions never jump between q and -q.
    """
    transforms = np.asarray(transforms, dtype=np.float64)
    quats = Rotation.from_matrix(transforms[:, :3, :3]).as_quat()
    quats = make_continuous(quats)
    return np.concatenate([transforms[:, :3, 3], quats], axis=1)


def poses_to_matrices(poses: np.ndarray) -> np.ndarray:
    """(T, 7) [x, y, z, qx, qy, qz, qw] -> (T, 4, 4) homogeneous transforms (the quaternion normalised)."""
    poses = np.asarray(poses, dtype=np.float64)
    out = np.tile(np.eye(4), (len(poses), 1, 1))
    out[:, :3, :3] = Rotation.from_quat(poses[:, 3:]).as_matrix()
    out[:, :3, 3] = poses[:, :3]
    return out


def make_continuous(quats: np.ndarray) -> np.ndarray:
    """Flip signs so q[0] has qw >= 0 and consecutive quaternions have a non-negative dot product."""
    quats = np.array(quats, dtype=np.float64, copy=True)
    if len(quats) == 0:
        return quats
    if quats[0, 3] < 0:
        quats[0] = -quats[0]
    for i in range(1, len(quats)):
        if np.dot(quats[i], quats[i - 1]) < 0:
            quats[i] = -quats[i]
    return quats


def homogeneous(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """3x3 rotation and 3-vector translation -> 4x4 transform."""
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = np.asarray(translation).reshape(3)
    return out


def quaternion_distance(q: np.ndarray, q_hat: np.ndarray) -> np.ndarray:
    """The paper's orientation error 1 - <q, q_hat>^2: 0 for equal rotations, 1 at 180 degrees."""
    q = _unit(q)
    q_hat = _unit(q_hat)
    return 1.0 - np.sum(q * q_hat, axis=-1) ** 2


def geodesic_angle_deg(q: np.ndarray, q_hat: np.ndarray) -> np.ndarray:
    """Rotation angle of q^-1 q_hat in degrees, sign-invariant."""
    dot = np.abs(np.sum(_unit(q) * _unit(q_hat), axis=-1))
    return np.degrees(2.0 * np.arccos(np.clip(dot, 0.0, 1.0)))


def _unit(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def align_signs(poses: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Flip each pose's quaternion to the sign nearer `reference`'s at the same step.

    Used so a commanded pose and the current pose it is compared with never differ by q vs -q.
    """
    poses = np.array(poses, dtype=np.float64, copy=True)
    flip = np.sum(poses[:, 3:] * reference[:, 3:], axis=1) < 0
    poses[flip, 3:] *= -1
    return poses
