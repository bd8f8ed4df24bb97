"""LeRobot's dataset classes and functions: reading datasets, aggregating them, LeRobot's own recording
path (the benchmark's and the tests' reference), and the functions whose results the converter
reproduces without importing LeRobot (lerobot_compat.formats), for the tests that compare.

LeRobot 0.6 moved `LeRobotDatasetMetadata` and `CODEBASE_VERSION` to `lerobot.datasets.dataset_metadata`,
the feature helpers to `lerobot.datasets.feature_utils` / `lerobot.utils.feature_utils`, the JSON helpers
to `lerobot.datasets.io_utils`, the encoder settings to `lerobot.configs.video`, and a dataset's reading
to a `DatasetReader` it owns; 0.4.4 keeps them in `lerobot_dataset` and `utils`.
"""

from __future__ import annotations

from pathlib import Path

import torch
from lerobot.datasets.aggregate import aggregate_datasets
from lerobot.datasets.compute_stats import (
    aggregate_stats,
    auto_downsample_height_width,
    get_feature_stats,
    sample_indices,
)
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.datasets.utils import INFO_PATH, create_lerobot_dataset_card
from lerobot.datasets.video_utils import _default_decoder_cache, get_video_info
from lerobot.utils.constants import HF_LEROBOT_HOME

try:  # LeRobot >= 0.6
    from lerobot.datasets.dataset_metadata import CODEBASE_VERSION, LeRobotDatasetMetadata
except ImportError:  # 0.4.4
    from lerobot.datasets.lerobot_dataset import CODEBASE_VERSION, LeRobotDatasetMetadata
try:
    from lerobot.datasets.feature_utils import get_hf_features_from_features
    from lerobot.utils.feature_utils import dataset_to_policy_features
except ImportError:
    from lerobot.datasets.utils import dataset_to_policy_features, get_hf_features_from_features
try:
    from lerobot.datasets.io_utils import load_info, write_info
except ImportError:
    from lerobot.datasets.utils import load_info, write_info

__all__ = [
    "CODEBASE_VERSION",
    "HF_LEROBOT_HOME",
    "INFO_PATH",
    "LeRobotDataset",
    "LeRobotDatasetMetadata",
    "aggregate_datasets",
    "aggregate_stats",
    "auto_downsample_height_width",
    "create_lerobot_dataset_card",
    "create_recording_dataset",
    "dataset_to_policy_features",
    "decode_episode_frames",
    "delta_indices",
    "finish_recording",
    "forget_video_decoders",
    "get_feature_stats",
    "get_hf_features_from_features",
    "lerobot_encoder_options",
    "lerobot_video_info",
    "load_info",
    "returns_uint8",
    "sample_indices",
    "viewer_series_names",
    "write_info",
]


def _encoder_config(vcodec: str):
    from lerobot.configs.video import RGBEncoderConfig

    return RGBEncoderConfig(vcodec=vcodec)


def lerobot_encoder_options(vcodec: str, threads: int = 1) -> dict[str, str]:
    """The encoder options LeRobot itself resolves for `vcodec` with `threads` threads (ValueError for a
    codec it does not accept)."""
    try:
        config = _encoder_config(vcodec)
    except ImportError:  # 0.4.4
        from lerobot.datasets.video_utils import _get_codec_options, resolve_vcodec

        codec = resolve_vcodec(vcodec)
        options = _get_codec_options(codec)
        options["svtav1-params" if codec == "libsvtav1" else "threads"] = (
            f"lp={threads}" if codec == "libsvtav1" else str(threads)
        )
        return options
    return config.get_codec_options(threads, as_strings=True)


def lerobot_video_info(path: Path | str, vcodec: str) -> dict:
    """The `info` LeRobot records for a video feature whose episodes it encoded with `vcodec` into `path`."""
    try:
        config = _encoder_config(vcodec)
    except ImportError:  # 0.4.4
        return get_video_info(path)
    return get_video_info(path, video_encoder=config)


def create_recording_dataset(
    repo_id: str,
    fps: int,
    features: dict,
    root: Path,
    robot_type: str,
    image_writer_threads: int,
    vcodec: str,
) -> LeRobotDataset:
    """An empty dataset to record into with `add_frame` / `save_episode` (lerobot-record's path), its
    videos encoded with `vcodec` (0.6 takes the codec in an encoder config)."""
    try:
        codec = {"rgb_encoder": _encoder_config(vcodec)}
    except ImportError:  # 0.4.4
        codec = {"vcodec": vcodec}
    return LeRobotDataset.create(
        repo_id,
        fps=fps,
        features=features,
        root=root,
        robot_type=robot_type,
        use_videos=True,
        image_writer_threads=image_writer_threads,
        **codec,
    )


def finish_recording(dataset: LeRobotDataset) -> None:
    """Close what `create_recording_dataset` opened: parquet writers, then its image writer (0.6's
    `finalize` stops that itself)."""
    dataset.finalize()
    stop_image_writer = getattr(dataset, "stop_image_writer", None)
    if stop_image_writer is not None:
        stop_image_writer()


def _reader(dataset: LeRobotDataset):
    """What answers item queries: 0.6's DatasetReader (created on first use), 0.4.4's dataset itself."""
    ensure_reader = getattr(dataset, "_ensure_reader", None)
    return ensure_reader() if ensure_reader is not None else dataset


def forget_video_decoders() -> None:
    """Drop LeRobot's process-wide cache of open torchcodec decoders (keyed by file path).

    Called first thing in a forked worker: the decoders it inherited share their file offsets with the
    parent's, so reading through them would corrupt the parent's decoding and its own.
    """
    from lerobot.datasets import video_utils

    cache = getattr(video_utils, "_default_decoder_cache", None)
    if cache is not None:
        cache.clear()


def delta_indices(dataset: LeRobotDataset) -> dict[str, list[int]] | None:
    """The frame offsets of each windowed feature (from `delta_timestamps`), None without windows."""
    return _reader(dataset).delta_indices


def returns_uint8(dataset: LeRobotDataset) -> bool:
    """Whether the dataset's items carry uint8 camera frames (0.6's lerobot-train asks for them and
    scales them to [0, 1] itself) rather than float frames in [0, 1]."""
    return bool(getattr(dataset, "_return_uint8", False))


def decode_episode_frames(
    dataset: LeRobotDataset, episode_index: int, video_key: str, timestamps: list[float]
) -> torch.Tensor:
    """(N, 3, H, W) frames of one camera at episode-relative timestamps, via LeRobot's own reader.

    No supported release has a public batched per-episode decode; `_query_videos` is what an item
    query uses and applies the episode's offset inside the concatenated mp4.
    """
    query = {video_key: list(timestamps)}
    try:
        frames = _reader(dataset)._query_videos(query, episode_index)[video_key]
    except RuntimeError:
        # LeRobot keeps one torchcodec decoder per file for the whole process (video_utils'
        # _default_decoder_cache). Under LeRobot 0.4.4 such a shared decoder was seen to fail a seek
        # ("Could not push packet to decoder: Invalid data found when processing input") on frames a
        # fresh decoder reads from the same file: decode once more with fresh decoders, and let a
        # second failure (a damaged file) propagate.
        _default_decoder_cache.clear()
        frames = _reader(dataset)._query_videos(query, episode_index)[video_key]
    return frames.unsqueeze(0) if frames.dim() == 3 else frames  # LeRobot squeezes a single timestamp


def viewer_series_names(dataset: LeRobotDataset, key: str) -> list[str]:
    """The names `lerobot-dataset-viz` gives a vector feature's lines (LeRobot >= 0.6; needs its viz
    extra, rerun). Raises ImportError where either is missing."""
    from lerobot.scripts.lerobot_dataset_viz import get_feature_names

    return get_feature_names(dataset, key)
