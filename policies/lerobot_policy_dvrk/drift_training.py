"""Training against compounding error: what one-step training on the recording never shows a policy.

Offline, every window comes from the recorded path and its setpoint is the operator's command, so a
policy that repeats its last commanded step is nearly always right. In closed loop the setpoint is the
policy's own last command and the arm is wherever its commands put it: a wrong step is copied and the
arm drifts. Three changes to a training batch (each a config field, off at 0) work against that:

- **off-path windows** (`drift_offset_m`, `drift_command_noise_m`, `drift_prob`): a share of the
  items sees arm 2 where a closed loop with wrong commands would have put it: an offset off the
  recorded path at the window's first frame, and errors on each command of the window that the arm
  then followed by `follow_gain` (the simulated dVRK's follow model: the arm covers that part of the way
  to its command in a period, the rest of its motion a disturbance, which stays as recorded). Arm 1 and
  the cameras stay as recorded. The label is the recorded command, projected onto the command cap
  around the moved pose: the capped step back toward the recorded path (fed that command the arm closes
  `follow_gain` of the gap a period). What the window shows that is the same on and off the path is the
  disturbance (the motion the commands do not explain), so that is what such a label teaches the policy
  to read;
- **setpoint dropout** (`setpoint_dropout`): a share of the items shows no setpoint, as at a trial's
  first frame (the setpoint is the measured pose, the flag 0), so that the next command has to come
  from what the policy sees besides its own last command;
- **weighting the steps where the motion changes** (`change_weight`): each item's loss is weighted by
  1 + `change_weight` x how far its label is from repeating the last commanded step (step units), the
  weights scaled to a mean of 1 over the batch: the start of a trial (where the last step is zero and
  the command is not) and every change of pace count more than the long stretches copying gets right.
"""

from __future__ import annotations

import torch
from torch import Tensor

from lerobot_dvrk.core.lerobot_compat.policies import OBS_STATE
from lerobot_dvrk.core.schema import SETPOINT, SETPOINT_VALID

from .configuration_dvrk import DvrkConfig
from .pose_codec import NORMALIZER_EPS, PoseCodec

POSITION = slice(0, 3)


def drift_training_batch(
    batch: dict[str, Tensor], target: Tensor, config: DvrkConfig, codec: PoseCodec
) -> tuple[dict[str, Tensor], Tensor, Tensor | None]:
    """The batch, per-item target poses (B, 7, metres) and loss weights (B,) or None, after the
    config's off-path windows, setpoint dropout and change weighting (a new dict; the input is not
    modified)."""
    batch = dict(batch)
    if config.use_setpoint and config.setpoint_dropout > 0:
        drop_setpoint(batch, codec, _items(batch, config.setpoint_dropout))
    if (config.drift_offset_m > 0 or config.drift_command_noise_m > 0) and config.drift_prob > 0:
        moved = _items(batch, config.drift_prob)
        state_offset, setpoint_offset = follow_model_errors(
            batch[OBS_STATE], config.drift_offset_m, config.drift_command_noise_m, config.follow_gain
        )
        mask = moved.reshape((-1,) + (1,) * (state_offset.dim() - 1))
        batch, target = move_off_path(
            batch, target, state_offset * mask, setpoint_offset * mask, codec, config.max_step_m
        )
    weights = None
    if config.change_weight > 0:
        weights = change_weights(batch, target, codec, config.change_weight, config.use_setpoint)
    return batch, target, weights


def _items(batch: dict[str, Tensor], probability: float) -> Tensor:
    """(B,) float mask: 1 for each item chosen with `probability`."""
    state = batch[OBS_STATE]
    return (torch.rand(state.shape[0], device=state.device) < probability).to(state.dtype)


def follow_model_errors(
    state: Tensor, offset_m: float, command_noise_m: float, gain: float
) -> tuple[Tensor, Tensor]:
    """Random position errors (metres) of arm 2 and of its setpoint over a window shaped like `state`
    ((B, T, 7), or (B, 7) for one frame), consistent with the follow model: e_0 ~ N(0, offset_m^2),
    each setpoint off by d_k ~ N(0, command_noise_m^2) and e_k = (1 - gain) e_(k-1) + gain d_k."""
    window = state.reshape(state.shape[0], -1, state.shape[-1])
    items, steps = window.shape[:2]
    command = torch.randn(items, steps, 3, device=state.device) * command_noise_m
    errors = [torch.randn(items, 3, device=state.device) * offset_m]
    for k in range(1, steps):
        errors.append((1.0 - gain) * errors[-1] + gain * command[:, k])
    arm = torch.stack(errors, dim=1)
    shape = (*state.shape[:-1], 3)
    return arm.reshape(shape), command.reshape(shape)


def move_off_path(
    batch: dict[str, Tensor],
    target: Tensor,
    state_offset: Tensor,
    setpoint_offset: Tensor,
    codec: PoseCodec,
    max_step_m: float | None,
) -> tuple[dict[str, Tensor], Tensor]:
    """Arm 2's observed position (in the normalised state) moved by `state_offset` and its setpoint by
    `setpoint_offset` (metres, shaped like the state's positions); the target's position becomes the
    recorded command seen from the moved newest pose, projected onto the cap (items not moved at their
    newest frame keep their target exactly)."""
    batch = dict(batch)
    state = batch[OBS_STATE]
    moved_state = state.clone()
    scale = codec.state_std[POSITION] + NORMALIZER_EPS
    moved_state[..., POSITION] = state[..., POSITION] + state_offset / scale
    batch[OBS_STATE] = moved_state
    if SETPOINT in batch:
        setpoint = batch[SETPOINT].clone()
        setpoint[..., POSITION] = setpoint[..., POSITION] + setpoint_offset.reshape(
            setpoint[..., POSITION].shape
        )
        batch[SETPOINT] = setpoint
    newest = _newest(codec.state_to_raw(moved_state))[:, POSITION]
    step = target[:, POSITION] - newest
    if max_step_m is not None:
        norm = step.norm(dim=-1, keepdim=True).clamp_min(1e-12)
        step = step * (max_step_m / norm).clamp(max=1.0)
    moved = (_newest(state_offset) != 0).any(dim=-1, keepdim=True)
    target = target.clone()
    target[:, POSITION] = torch.where(moved, newest + step, target[:, POSITION])
    return batch, target


def drop_setpoint(batch: dict[str, Tensor], codec: PoseCodec, dropped: Tensor) -> None:
    """For the items of `dropped` (B,) mask, the setpoint window becomes the measured poses and the
    flag 0: what the robot reports while nothing has been commanded (in place on `batch`'s dict)."""
    keep = dropped == 0
    raw_state = codec.state_to_raw(batch[OBS_STATE])
    setpoint = batch[SETPOINT]
    shape = (-1,) + (1,) * (setpoint.dim() - 1)
    batch[SETPOINT] = torch.where(keep.reshape(shape), setpoint, raw_state.reshape(setpoint.shape))
    valid = batch[SETPOINT_VALID]
    batch[SETPOINT_VALID] = valid * keep.reshape((-1,) + (1,) * (valid.dim() - 1)).to(valid.dtype)


def change_weights(
    batch: dict[str, Tensor], target: Tensor, codec: PoseCodec, weight: float, use_setpoint: bool
) -> Tensor:
    """(B,) loss weights, mean 1: 1 + `weight` x |label step - last commanded step| in step units.

    The last commanded step is s2_t - d_{t-1} over a window (zero for one frame, and without the
    setpoint: then the label's step itself counts)."""
    raw = codec.state_to_raw(batch[OBS_STATE])
    newest = _newest(raw)[:, POSITION]
    label_step = target[:, POSITION] - newest
    base = torch.zeros_like(label_step)
    if use_setpoint and raw.dim() == 3 and raw.shape[1] > 1:
        base = batch[SETPOINT].reshape(raw.shape)[:, -1, POSITION] - raw[:, -2, POSITION]
    change = (label_step - base).norm(dim=-1) / codec.step_scale_m
    weights = 1.0 + weight * change
    return weights / weights.mean()


def _newest(values: Tensor) -> Tensor:
    """The newest frame (B, d) of a window (B, T, d), or the frame itself (B, d)."""
    return values[:, -1] if values.dim() == 3 else values
