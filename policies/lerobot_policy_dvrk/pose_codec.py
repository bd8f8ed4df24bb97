"""From network outputs to the next pose, and the pose loss.

The pre-processor hands the policy mean/std-normalised `observation.state` and `action`; the
post-processor un-normalises the action the policy returns. In between, the policy needs metres and
quaternions: to add a predicted step to the current pose, to normalise a quaternion, and to measure
errors in physical units. This module keeps the same statistics the processors use (saved with the
weights, so a policy loaded alone still decodes) and does those conversions.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from lerobot_dvrk.core.lerobot_compat.policies import ACTION, OBS_STATE

from . import rotations

POSE_DIM = 7
OUTPUT_DIMS = {"absolute": 7, "delta": 6}
"""Network outputs per mode: a normalised pose, or a step (3 position + 3 rotation-vector values)."""

NORMALIZER_EPS = 1e-8
"""LeRobot's NormalizerProcessorStep divides by std + eps with this eps; the inverse here matches it."""


class PoseCodec(nn.Module):
    """Normalisation statistics of state and action, output decoding and the pose loss."""

    def __init__(
        self,
        output_mode: str,
        step_scale_m: float,
        step_scale_rad: float,
        loss: str,
        rotation_loss_weight: float,
        dataset_stats: dict | None = None,
        max_step_m: float | None = None,
    ):
        super().__init__()
        self.output_mode = output_mode
        self.step_scale_m = step_scale_m
        self.step_scale_rad = step_scale_rad
        self.max_step_m = max_step_m
        self.loss = loss
        self.rotation_loss_weight = rotation_loss_weight
        for name in ("state", "action"):
            self.register_buffer(f"{name}_mean", torch.zeros(POSE_DIM))
            self.register_buffer(f"{name}_std", torch.ones(POSE_DIM))
        if dataset_stats is not None:
            self.set_stats(dataset_stats)

    @property
    def output_dim(self) -> int:
        return OUTPUT_DIMS[self.output_mode]

    def set_stats(self, dataset_stats: dict) -> None:
        """Copy the state/action mean and std the processors normalise with (missing keys: identity)."""
        for name, key in (("state", OBS_STATE), ("action", ACTION)):
            stats = dataset_stats.get(key)
            if not stats:
                continue
            for stat in ("mean", "std"):
                value = torch.as_tensor(stats[stat], dtype=torch.float32).reshape(POSE_DIM)
                getattr(self, f"{name}_{stat}").copy_(value)

    def state_to_raw(self, state: Tensor) -> Tensor:
        return state * (self.state_std + NORMALIZER_EPS) + self.state_mean

    def action_to_raw(self, action: Tensor) -> Tensor:
        return action * (self.action_std + NORMALIZER_EPS) + self.action_mean

    def action_to_normalized(self, pose: Tensor) -> Tensor:
        return (pose - self.action_mean) / (self.action_std + NORMALIZER_EPS)

    def decode(self, output: Tensor, state_raw: Tensor, base_step: Tensor | None = None) -> Tensor:
        """Network output (..., output_dim) and current pose (..., 7) -> next pose (..., 7) in metres.

        In delta mode the position step is `base_step` (metres, e.g. the last commanded step) plus
        the predicted correction, projected onto the command cap. The quaternion is normalised and
        given the sign of the current orientation's.
        """
        if self.output_mode == "delta":
            step = output[..., :3] * self.step_scale_m
            if base_step is not None:
                step = step + base_step
            position = state_raw[..., :3] + self.limit_step(step)
            step = rotations.from_rotation_vector(output[..., 3:6] * self.step_scale_rad)
            quaternion = rotations.multiply(state_raw[..., 3:], step)
        else:
            raw = self.action_to_raw(output)
            position = raw[..., :3] if base_step is None else raw[..., :3] + base_step
            quaternion = raw[..., 3:]
        quaternion = rotations.align_sign(rotations.unit(quaternion), state_raw[..., 3:])
        return torch.cat([position, quaternion], dim=-1)

    def limit_step(self, step: Tensor) -> Tensor:
        """Project a position step (..., 3) in metres onto the ball of radius `max_step_m`.

        Every recorded command lies in that ball around the current position, and projecting onto a
        convex set that holds the target never moves a prediction away from it.
        """
        if self.max_step_m is None:
            return step
        norm = step.norm(dim=-1, keepdim=True).clamp_min(1e-12)
        return step * (self.max_step_m / norm).clamp(max=1.0)

    def steps_from(self, poses: Tensor, reference: Tensor) -> Tensor:
        """Poses (S, T, 7) relative to reference poses (S, 7), in step units: position (3) and the
        rotation vector of reference^-1 * pose (3). The inverse of what `decode` does in delta mode."""
        position = (poses[..., :3] - reference[:, None, :3]) / self.step_scale_m
        relative = rotations.multiply(rotations.conjugate(reference[:, None, 3:]), poses[..., 3:])
        return torch.cat([position, rotations.to_rotation_vector(relative) / self.step_scale_rad], dim=-1)

    def pose_loss(
        self, predicted: Tensor, target: Tensor, weights: Tensor | None = None
    ) -> tuple[Tensor, dict[str, float]]:
        """Loss between poses (S, 7) in metres, both terms in step units (so that 1 = one typical
        step); `weights` (S,) weight each sample's terms (None: all alike)."""
        position_error = (predicted[..., :3] - target[..., :3]) / self.step_scale_m
        angle_error = rotations.angle_between(predicted[..., 3:], target[..., 3:]) / self.step_scale_rad
        if self.loss == "mse":
            position, rotation = position_error.square().mean(dim=-1), angle_error.square()
        elif self.loss == "l2":  # the mean Euclidean position error: AvgPE itself, in step units
            position, rotation = position_error.norm(dim=-1), angle_error
        else:
            position, rotation = position_error.abs().mean(dim=-1), angle_error
        if weights is not None:
            position, rotation = position * weights, rotation * weights
        position_term, rotation_term = position.mean(), rotation.mean()
        loss = position_term + self.rotation_loss_weight * rotation_term
        with torch.no_grad():
            position_mm = (predicted[..., :3] - target[..., :3]).norm(dim=-1).mean() * 1e3
        info = {
            "position_loss": position_term.item(),
            "rotation_loss": rotation_term.item(),
            "position_error_mm": position_mm.item(),
        }
        return loss, info
