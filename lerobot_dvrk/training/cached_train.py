"""`lerobot-dvrk train -- <lerobot-train arguments>`: lerobot-train with its frames from a frame cache.

The run is LeRobot's own `lerobot-train` (same arguments, logs, checkpoints and resulting policy), with
one change: the dataset it builds is wrapped in `FrameCachedDataset`, so its items come from frames
decoded once at the policy's `image_size` (lerobot_dvrk.training.frame_cache) instead of decoding 24 frames an
item. The first run on a dataset builds the cache; later runs reuse it. For the dvrk policies without
`crop_shape` and without image transforms (those need full frames): use plain `lerobot-train` there.

Also runnable as `python -m lerobot_dvrk.training.cached_train [--frame-cache DIR] <lerobot-train arguments>`.
Torch and LeRobot are imported only to train, so that defining the arguments (`--help`) costs nothing.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

# LeRobot's own default of DataLoader workers; more than the machine's cores only adds start-up time
# and torch's "suggested max number of worker" warning.
LEROBOT_NUM_WORKERS = 4


def frame_size(policy_config) -> int:
    """The square side the policy resizes frames to, which the cache then stores."""
    size = getattr(policy_config, "resolved_image_size", None)
    if size is None:
        raise ValueError(
            f"frame cache: policy type {policy_config.type!r} has no image_size; use lerobot-train"
        )
    if getattr(policy_config, "crop_shape", None) is not None:
        raise ValueError("frame cache: crop_shape crops full frames before resizing; use lerobot-train")
    return size


def frame_cache_wrapper(cache_dir: Path | None = None, workers: int | None = None):
    """A lerobot-train dataset wrapper: each dataset it builds becomes a FrameCachedDataset of itself."""
    from lerobot_dvrk.training.frame_cache import FrameCachedDataset, ensure_frame_cache

    def wrap(cfg, dataset):
        size = frame_size(cfg.policy)
        video_backend = cfg.dataset.video_backend
        cache = ensure_frame_cache(cfg.dataset.repo_id, dataset.root, size, cache_dir, video_backend, workers)
        logging.info("frame cache: serving %s frames at %dpx from %s", cfg.dataset.repo_id, size, cache)
        return FrameCachedDataset(dataset, cache, getattr(cfg.policy, "image_keys", None))

    return wrap


def usable_cores() -> int:
    """The cores this process may run on (its affinity, which a container or `taskset` narrows)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def with_default_workers(train_args: list[str]) -> list[str]:
    """`train_args` with `--num_workers` set to LeRobot's default capped at the usable cores, unless given.

    Frames come from the cache, so a worker only slices arrays: one per core keeps the main process fed.
    """
    if any(word == "--num_workers" or word.startswith("--num_workers=") for word in train_args):
        return train_args
    return [*train_args, f"--num_workers={min(LEROBOT_NUM_WORKERS, usable_cores())}"]


def train(train_args: list[str], cache_dir: Path | None = None, workers: int | None = None) -> None:
    """Run lerobot-train on `train_args` with every dataset it builds served from the frame cache."""
    from lerobot_dvrk.core.lerobot_compat.runtime import run_lerobot_train

    run_lerobot_train(with_default_workers(train_args), frame_cache_wrapper(cache_dir, workers))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--frame-cache", type=Path, help="cache folder (default: under ~/.cache/lerobot_dvrk)"
    )
    parser.add_argument("--cache-workers", type=int, help="processes building the cache (default: all cores)")
    parser.add_argument("train_args", nargs=argparse.REMAINDER, help="-- then lerobot-train's arguments")


def lerobot_train_arguments(args: argparse.Namespace, extra: list[str] = ()) -> list[str]:
    """The arguments for lerobot-train: everything after `--` (or not known here)."""
    train_args = [*args.train_args, *extra]
    return train_args[1:] if train_args[:1] == ["--"] else train_args


def run(args: argparse.Namespace, extra: list[str] = ()) -> int:
    train(lerobot_train_arguments(args, extra), args.frame_cache, args.cache_workers)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lerobot_dvrk.training.cached_train", description=__doc__)
    add_arguments(parser)
    return run(*parser.parse_known_args(argv))


if __name__ == "__main__":
    sys.exit(main())
