"""What the installed LeRobot writes on disk, known without importing it.

The converters write LeRobot's v3.0 dataset layout themselves (numpy, pyarrow and PyAV), because
importing torch and LeRobot's dataset classes costs seconds that a conversion, which needs neither,
should not pay. The few facts of that layout that a LeRobot release decides are kept here, per
release: the file layout and its rotation sizes, the encoder options of each codec, the keys of a video
feature's `info`, where datasets live by default. `tests/core/test_lerobot_formats.py` checks every
value against the installed LeRobot itself, so a release that changes one fails there, not in a user's
conversion.
"""

from __future__ import annotations

import os
from pathlib import Path

from packaging.version import Version

from lerobot_dvrk.core.lerobot_compat import LEROBOT_VERSION

CODEBASE_VERSION = "v3.0"
"""The dataset format version every supported release reads and writes."""

INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"

CHUNKS_SIZE = 1000
"""Files per chunk folder before the next chunk starts."""
DATA_FILES_SIZE_IN_MB = 100
"""A data parquet file takes episodes until it would reach this size."""
VIDEO_FILES_SIZE_IN_MB = 200
"""A camera's video file takes episodes until it would reach this size."""

DEFAULT_FEATURES: dict[str, dict] = {
    "timestamp": {"dtype": "float32", "shape": (1,), "names": None},
    "frame_index": {"dtype": "int64", "shape": (1,), "names": None},
    "episode_index": {"dtype": "int64", "shape": (1,), "names": None},
    "index": {"dtype": "int64", "shape": (1,), "names": None},
    "task_index": {"dtype": "int64", "shape": (1,), "names": None},
}
"""The features LeRobot adds to every dataset, in its order (after the dataset's own)."""

QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
"""LeRobot's DEFAULT_QUANTILES, stored as q01, q10, q50, q90, q99."""
QUANTILE_BINS = 5000
"""Histogram bins LeRobot's quantile estimate interpolates within."""

_EXTREMES_SINCE = Version("0.7")
QUANTILES_AGGREGATE_BY_EXTREMES = LEROBOT_VERSION >= _EXTREMES_SINCE
"""How episodes' quantiles combine into the dataset's: from LeRobot 0.7 on the lowest of the episodes'
(quantiles up to the median) or the highest (above it); before, their frame-weighted mean."""

VCODECS = ("libsvtav1", "h264")
"""The codecs `--vcodec` takes: LeRobot's default (AV1) and the fast one its recording offers."""

_ENCODER_INFO_SINCE = Version("0.6")
"""LeRobot 0.6 started recording the encoder settings in each video feature's `info`."""


def encoder_options(vcodec: str, threads: int = 1) -> dict[str, str]:
    """The encoder options LeRobot's own video encoding uses for `vcodec`, with `threads` threads.
    Raises ValueError for a codec outside VCODECS."""
    if vcodec == "libsvtav1":
        params = f"lp={threads}" if LEROBOT_VERSION < _ENCODER_INFO_SINCE else f"fast-decode=0:lp={threads}"
        return {"g": "2", "crf": "30", "preset": "12", "svtav1-params": params}
    if vcodec == "h264":
        return {"g": "2", "crf": "30", "threads": str(threads)}
    raise ValueError(f"unknown video codec {vcodec!r}: use one of {', '.join(VCODECS)}")


def video_feature_info(codec_name: str, vcodec: str, height: int, width: int, fps: int) -> dict:
    """A video feature's `info` in meta/info.json, keys in the installed release's order: what the
    stream is (`codec_name` as the container names it, e.g. 'av1'), then (0.6 on) how it was encoded."""
    stream = {
        "video.height": height,
        "video.width": width,
        "video.codec": codec_name,
        "video.pix_fmt": "yuv420p",
    }
    if LEROBOT_VERSION < _ENCODER_INFO_SINCE:
        return {
            **stream,
            "video.is_depth_map": False,
            "video.fps": fps,
            "video.channels": 3,
            "has_audio": False,
        }
    return {
        **stream,
        "video.fps": fps,
        "video.channels": 3,
        "has_audio": False,
        "video.g": 2,
        "video.crf": 30,
        "video.preset": 12 if vcodec == "libsvtav1" else None,
        "video.fast_decode": 0,
        "video.video_backend": "pyav",
        "video.extra_options": {},
        "is_depth_map": False,
    }


def lerobot_home() -> Path:
    """Where LeRobot keeps datasets by default: $HF_LEROBOT_HOME, else $HF_HOME/lerobot."""
    hf_home = os.getenv("HF_HOME", os.path.join(os.getenv("XDG_CACHE_HOME", "~/.cache"), "huggingface"))
    return Path(os.getenv("HF_LEROBOT_HOME", Path(hf_home).expanduser() / "lerobot")).expanduser()
