"""LeRobot's own ACT and Diffusion Policy, tiny, with this package's steps: the arguments several tests
train them with."""

from __future__ import annotations

TINY_ACT = (
    "--policy.type=act",
    "--policy.pretrained_backbone_weights=null",
    "--policy.dim_model=16",
    "--policy.n_heads=2",
    "--policy.dim_feedforward=32",
    "--policy.n_encoder_layers=1",
    "--policy.n_decoder_layers=1",
)
"""A one-layer ACT a few channels wide (ResNet18 from random weights: nothing is downloaded)."""


def processor_train(*options: str) -> tuple[str, ...]:
    """`python` arguments of lerobot_dvrk.training.processor_train with `options`, up to the `--` that
    precedes lerobot-train's arguments."""
    return ("-m", "lerobot_dvrk.training.processor_train", *options, "--")


def relative_act(*options: str, chunk_size: int) -> tuple[str, ...]:
    """A tiny relative-action (tool frame) ACT on p2_left at 32x40, with `options` for processor_train."""
    steps = processor_train("--cameras=p2_left", "--resize=32,40", *options, "--relative-actions=tool")
    return (*steps, *TINY_ACT, f"--policy.chunk_size={chunk_size}")


TINY_DIFFUSION = (
    "--policy.type=diffusion",
    "--policy.pretrained_backbone_weights=null",
    "--policy.down_dims=[16,32]",
    "--policy.spatial_softmax_num_keypoints=8",
    "--policy.diffusion_step_embed_dim=16",
    "--policy.num_inference_steps=2",
)
"""A Diffusion Policy whose U-Net is a few channels wide, two denoising steps at inference."""


def relative_diffusion(*options: str, horizon: int, n_action_steps: int) -> tuple[str, ...]:
    """A tiny relative-action (tool frame) Diffusion Policy on p2_left at 32x40 (its own resize option),
    with `options` for processor_train."""
    steps = processor_train("--cameras=p2_left", *options, "--relative-actions=tool")
    return (
        *steps,
        *TINY_DIFFUSION,
        "--policy.resize_shape=[32,40]",
        f"--policy.horizon={horizon}",
        f"--policy.n_action_steps={n_action_steps}",
        # LeRobot's horizon - n_action_steps - n_obs_steps + 1, at its default of 2 observation steps
        f"--policy.drop_n_last_frames={horizon - n_action_steps - 1}",
    )
