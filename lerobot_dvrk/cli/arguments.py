"""Argument types and checks the commands share: each mistake becomes one message that says the fix.

An argparse type raises ArgumentTypeError, which the parser reports as a usage error naming the option.
Nothing here imports torch or LeRobot: check_device, which needs torch, imports it when a command's
run() calls it, and raises UsageError itself.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from lerobot_dvrk.cli.errors import UsageError
from lerobot_dvrk.core.trials import parse_trials

PRETRAINED = Path("checkpoints") / "last" / "pretrained_model"
"""Where lerobot-train leaves the last checkpoint's policy, under its output_dir."""


def trial_numbers(text: str) -> list[int]:
    """'1-50,52' -> [1, ..., 50, 52]."""
    try:
        trials = parse_trials(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from err
    if not trials:
        raise argparse.ArgumentTypeError(f"no trial numbers in {text!r}: use e.g. 1-50,52")
    return trials


def positive_int(text: str) -> int:
    return _positive(text, int, "a whole number")


def positive_float(text: str) -> float:
    return _positive(text, float, "a number")


def _positive(text: str, kind: type, what: str):
    try:
        value = kind(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from err
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text} is not {what} above 0")
    return value


def existing_dir(text: str) -> Path:
    return _existing(text, "folder")


def existing_file(text: str) -> Path:
    return _existing(text, "file")


def _existing(text: str, kind: str) -> Path:
    path = Path(text)
    if not path.exists():
        raise argparse.ArgumentTypeError(f"{text}: no such {kind}")
    if path.is_dir() != (kind == "folder"):
        raise argparse.ArgumentTypeError(f"{text} is not a {kind}")
    if not os.access(path, os.R_OK | (os.X_OK if path.is_dir() else 0)):
        raise argparse.ArgumentTypeError(f"{text}: {kind} cannot be read (permission denied)")
    return path


def lerobot_dataset(text: str) -> Path:
    """A folder holding meta/info.json."""
    path = existing_dir(text)
    if not (path / "meta" / "info.json").is_file():
        raise argparse.ArgumentTypeError(
            f"{text} is not a LeRobot dataset (no meta/info.json): give the folder a conversion wrote"
        )
    return path


def pretrained_policy(text: str) -> Path:
    """A folder holding a saved policy's config.json (lerobot-train's pretrained_model)."""
    path = existing_dir(text)
    if (path / "config.json").is_file():
        return path
    hint = (
        f"did you mean {path / PRETRAINED}?"
        if (path / PRETRAINED / "config.json").is_file()
        else f"give a pretrained_model folder, e.g. <output_dir>/{PRETRAINED.as_posix()}"
    )
    raise argparse.ArgumentTypeError(f"{text} holds no config.json: {hint}")


def add_threads_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--threads",
        type=positive_int,
        default=None,
        help="torch CPU threads while stepping the policy (default: torch's); 1 is fastest for small models",
    )


def check_device(device: str | None) -> None:
    """A usage error for a torch device this machine does not have."""
    if device is None:
        return
    import torch

    try:
        kind = torch.device(device).type
    except RuntimeError as err:
        raise UsageError(f"unknown --device {device!r}: use cpu, cuda or mps") from err
    available = {"cuda": torch.cuda.is_available, "mps": torch.backends.mps.is_available}
    if kind in available and not available[kind]():
        raise UsageError(f"--device {device}: this machine has no {kind} device; use --device cpu")


def output_root(root: Path | None, repo_id: str, overwrite: bool) -> Path:
    """A conversion's output folder: `root`, else LeRobot's home for `repo_id`; an error when it is a
    file, or exists and `overwrite` was not given (nothing is replaced unasked)."""
    if root is None:
        from lerobot_dvrk.core.lerobot_compat.formats import lerobot_home

        root = lerobot_home() / repo_id
    if root.is_file():
        raise UsageError(f"--root {root} is a file: choose a folder")
    if root.exists() and not overwrite:
        raise UsageError(
            f"--root {root} already exists: pass --overwrite to replace it, or choose another --root"
        )
    return root
