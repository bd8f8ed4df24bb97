"""LeRobot's own ACT, tiny, with this package's steps: the arguments several tests train it with."""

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
