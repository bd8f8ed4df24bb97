"""Pose commands as motions from the measured pose, and back (the math of the relative-action steps).

A pose is [x, y, z (m), qx, qy, qz, qw] (the dataset's layout). Its motion from an anchor pose is seven
numbers of the same layout: the position difference and the rotation that takes the anchor's
orientation to the command's, as a unit quaternion with qw >= 0. `frame` says where both are written:

- `base`: in the arm's base frame, p_c - p_a and q_c q_a^-1, which inherit every error of the base
  frame's forward kinematics;
- `tool`: in the anchor's own tool frame, R_a^T (p_c - p_a) and q_a^-1 q_c: the motion as the
  instrument sees it, the same wherever the arm is.

Both are computed in float64 whatever the input's dtype, and returned in that dtype, so a command
converted to a motion and back is the command again to float32 precision.
"""

from __future__ import annotations

from typing import Literal

import torch
from torch import Tensor

from .rotations import align_sign, conjugate, multiply, unit

Frame = Literal["base", "tool"]
FRAMES: tuple[str, ...] = ("base", "tool")


def rotate(q: Tensor, v: Tensor) -> Tensor:
    """v (..., 3) rotated by the unit quaternion q (..., 4)."""
    qv, qw = q[..., :3], q[..., 3:]
    t = 2 * torch.cross(qv, v, dim=-1)
    return v + qw * t + torch.cross(qv, t, dim=-1)


def _check(frame: str) -> None:
    if frame not in FRAMES:
        raise ValueError(f"unknown frame {frame!r} for relative actions; expected one of {list(FRAMES)}")


def _broadcast(anchor: Tensor, poses: Tensor) -> Tensor:
    """anchor (B, 7) against poses (B, 7) or a chunk (B, K, 7)."""
    return anchor.unsqueeze(-2) if poses.ndim == anchor.ndim + 1 else anchor


def to_relative(poses: Tensor, anchor: Tensor, frame: Frame) -> Tensor:
    """The motion from `anchor` (B, 7) to each of `poses` (B, 7) or (B, K, 7), in `frame`."""
    _check(frame)
    p = poses.to(torch.float64)
    a = _broadcast(anchor.to(device=p.device, dtype=torch.float64), p)
    qa, qc = unit(a[..., 3:]), unit(p[..., 3:])
    offset = p[..., :3] - a[..., :3]
    if frame == "tool":
        offset = rotate(conjugate(qa), offset)
        rotation = multiply(conjugate(qa), qc)
    else:
        rotation = multiply(qc, conjugate(qa))
    rotation = torch.where(rotation[..., 3:] < 0, -rotation, rotation)
    return torch.cat([offset, rotation], dim=-1).to(poses.dtype)


def to_absolute(motions: Tensor, anchor: Tensor, frame: Frame) -> Tensor:
    """The poses reached by `motions` (B, 7) or (B, K, 7) from `anchor` (B, 7), in `frame`; the
    quaternion unit length, with the anchor's sign."""
    _check(frame)
    m = motions.to(torch.float64)
    a = _broadcast(anchor.to(device=m.device, dtype=torch.float64), m)
    qa, rotation = unit(a[..., 3:]), unit(m[..., 3:])
    offset = m[..., :3]
    if frame == "tool":
        offset = rotate(qa, offset)
        orientation = multiply(qa, rotation)
    else:
        orientation = multiply(rotation, qa)
    orientation = align_sign(unit(orientation), a[..., 3:])
    return torch.cat([a[..., :3] + offset, orientation], dim=-1).to(motions.dtype)
