"""A frame cache: every video frame of a converted dataset decoded once, at a policy's input size.

Why: a training item of the recurrent policies is a 4-step window of six cameras. For it LeRobot
decodes 24 frames and fetches each windowed vector column through `datasets`: on a CPU that, not the
policy, sets the pace of training (docs/performance.md). The cache keeps each camera's frames already
resized as the policies resize them (uint8 (N, 3, S, S) arrays, memory-mapped) and the vector columns
as in-memory tensors, and
`FrameCachedDataset` serves the same items as the `LeRobotDataset` it wraps: same keys, windows,
padding flags and dtypes; images (.., 3, S, S) instead of (.., 3, 244, 310). The dataset on disk is not
touched; the cache is a derived folder, rebuilt when the dataset or the size changes.

Images differ from resizing LeRobot's own frames on the fly only by the uint8 rounding of the resized
pixels (at most 0.5/255). A crop before the resize (`crop_shape`) needs full frames: not cached.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import logging
import multiprocessing
import os
import shutil
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import torch

from lerobot_dvrk.core.lerobot_compat.datasets import (
    LeRobotDataset,
    LeRobotDatasetMetadata,
    decode_episode_frames,
    delta_indices,
    forget_video_decoders,
    returns_uint8,
)
from lerobot_dvrk.core.progress import progress
from lerobot_dvrk_conversion.feature_sync import incremental_feature_sync
from lerobot_policy_dvrk.image_input import ImageInput

CACHE_FORMAT = 1
MANIFEST = "frame_cache.json"
DECODE_CHUNK = 48
"""Frames decoded per call while building: a bounded number of full-size float frames in memory."""


def default_cache_dir(root: Path, size: int) -> Path:
    """$LEROBOT_DVRK_CACHE (default ~/.cache/lerobot_dvrk)/frames/<dataset folder>-<path hash>/<size>px."""
    base = Path(os.environ.get("LEROBOT_DVRK_CACHE", Path.home() / ".cache" / "lerobot_dvrk"))
    root = Path(root).resolve()
    tag = hashlib.sha1(str(root).encode()).hexdigest()[:10]
    return base / "frames" / f"{root.name}-{tag}" / f"{size}px"


def dataset_fingerprint(root: Path) -> dict:
    """What the cached frames were decoded from: info.json and every video file's size and mtime."""
    root = Path(root)
    videos = sorted((root / "videos").rglob("*.mp4"))
    return {
        "info_sha1": hashlib.sha1((root / "meta" / "info.json").read_bytes()).hexdigest(),
        "videos": {str(p.relative_to(root)): [p.stat().st_size, p.stat().st_mtime_ns] for p in videos},
    }


def resize_to_cache(frames: torch.Tensor, size: int) -> np.ndarray:
    """(N, 3, H, W) float frames in [0, 1] -> (N, 3, size, size) uint8, resized by the policies' own
    ImageInput (bilinear, antialiased, no crop)."""
    with torch.no_grad():
        resized = ImageInput(size, crop_shape=None, crop_is_random=False).eval()(frames)
    return resized.mul(255).round_().clamp_(0, 255).to(torch.uint8).numpy()


def ensure_frame_cache(
    repo_id: str,
    root: Path,
    size: int,
    cache_dir: Path | None = None,
    video_backend: str | None = None,
    workers: int | None = None,
) -> Path:
    """The cache of `root` at `size`, built first if missing or made from other files; returns its folder.

    Building decodes every frame once with LeRobot's own reader (the dataset's `video_backend`), one
    camera per worker process (default: a worker per core). Processes of one machine that ask for the
    same cache at once (runs started together; the ranks of a multi-process run where the main rank's
    cache is not on a shared filesystem) build it once: one builds, holding `<cache folder>.lock`, the
    others wait for it and use what it built.
    """
    root = Path(root)
    cache_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir(root, size)
    expected = {"format": CACHE_FORMAT, "size": size, "dataset": dataset_fingerprint(root)}
    if _is_built(cache_dir, expected):
        return cache_dir
    with _build_lock(cache_dir):
        if not _is_built(cache_dir, expected):  # another process may have built it meanwhile
            _build(repo_id, root, size, cache_dir, expected, video_backend, workers)
    return cache_dir


def _is_built(cache_dir: Path, expected: dict) -> bool:
    manifest = cache_dir / MANIFEST
    return manifest.is_file() and _same_source(json.loads(manifest.read_text()), expected)


@contextlib.contextmanager
def _build_lock(cache_dir: Path):
    """An exclusive lock on `<cache_dir>.lock`, held while building (waits for another holder)."""
    cache_dir.parent.mkdir(parents=True, exist_ok=True)
    with open(cache_dir.with_name(cache_dir.name + ".lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _build(
    repo_id: str,
    root: Path,
    size: int,
    cache_dir: Path,
    expected: dict,
    video_backend: str | None,
    workers: int | None,
) -> Path:
    partial = cache_dir.with_name(cache_dir.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    with incremental_feature_sync():
        meta = LeRobotDatasetMetadata(repo_id, root=root)
    keys = list(meta.video_keys)
    logging.info("frame cache: decoding %d frames x %d cameras of %s at %dpx into %s",
                 meta.total_frames, len(keys), root, size, cache_dir)  # fmt: skip
    jobs = [(repo_id, root, key, size, partial / f"{key}.npy", video_backend) for key in keys]
    workers = max(1, min(workers or os.cpu_count() or 1, len(jobs)))
    list(progress(_decode_cameras(jobs, workers), f"frame cache {size}px", total=len(jobs), unit="camera"))
    info = {**expected, "video_keys": keys, "total_frames": meta.total_frames}
    (partial / MANIFEST).write_text(json.dumps(info, indent=1))
    shutil.rmtree(cache_dir, ignore_errors=True)
    os.replace(partial, cache_dir)
    return cache_dir


def _decode_cameras(jobs: list[tuple], workers: int) -> Iterator[None]:
    """Run the cameras' `_decode_camera` jobs, yielding as each camera is done."""
    if workers == 1:
        for job in jobs:
            yield _decode_camera(*job)
        return
    # fork: the workers start without re-importing torch and LeRobot; none has opened a decoder yet.
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) as pool:
        yield from pool.map(_decode_camera, *zip(*jobs, strict=True))


def _same_source(found: dict, expected: dict) -> bool:
    return all(found.get(key) == value for key, value in expected.items())


def _decode_camera(
    repo_id: str, root: Path, key: str, size: int, path: Path, video_backend: str | None
) -> None:
    """Every frame of camera `key` into `path`, row = the dataset's global frame index.

    One torch thread: resizing is a chain of small parallel regions, which a second thread slows
    down many times over on a busy 2-core machine (and the build already runs a worker per core).
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    forget_video_decoders()
    try:
        with incremental_feature_sync():
            dataset = LeRobotDataset(repo_id, root=root, video_backend=video_backend)
            timestamps = dataset.hf_dataset.with_format("numpy", columns=["timestamp"])[:]["timestamp"]
            episodes = dataset.meta.episodes
            bounds = zip(
                episodes["episode_index"],
                episodes["dataset_from_index"],
                episodes["dataset_to_index"],
                strict=True,
            )
        shape = (dataset.num_frames, 3, size, size)
        out = np.lib.format.open_memmap(path, mode="w+", dtype=np.uint8, shape=shape)
        for ep, start, end in bounds:
            for first in range(start, end, DECODE_CHUNK):
                last = min(first + DECODE_CHUNK, end)
                frames = decode_episode_frames(dataset, ep, key, timestamps[first:last].tolist())
                frames = frames.reshape(-1, *frames.shape[-3:])  # LeRobot squeezes a single frame to 3-d
                out[first:last] = resize_to_cache(frames, size)
        out.flush()
        del out
    finally:
        torch.set_num_threads(threads)


class FrameCachedDataset(torch.utils.data.Dataset):
    """The items of `dataset` (a LeRobotDataset, any episodes and delta_timestamps), images from the
    cache. Everything else about the dataset (meta, num_frames, episodes, ...) is the wrapped one's."""

    def __init__(self, dataset: LeRobotDataset, cache_dir: Path, video_keys: list[str] | None = None):
        """`video_keys`: the cameras items carry (default: all): a policy that reads fewer cameras is
        served only those, which is most of what an item costs to make."""
        if dataset.image_transforms is not None:
            raise ValueError("frame cache: image transforms are not supported (they would see cached frames)")
        manifest = json.loads((Path(cache_dir) / MANIFEST).read_text())
        all_keys = list(dataset.meta.video_keys)
        if manifest["video_keys"] != all_keys or manifest["total_frames"] != dataset.meta.total_frames:
            raise ValueError(f"frame cache {cache_dir} was built for another dataset than {dataset.root}")
        unknown = sorted(set(video_keys or []) - set(all_keys))
        if unknown:
            raise ValueError(f"frame cache: the dataset at {dataset.root} has no camera {unknown}")
        self.dataset = dataset
        self.cache_dir = Path(cache_dir)
        self.size = manifest["size"]
        self.video_keys = all_keys if video_keys is None else [k for k in all_keys if k in video_keys]
        columns = dataset.hf_dataset.with_format("numpy")[:]
        self._columns = {k: np.ascontiguousarray(v) for k, v in columns.items()}
        index = columns["index"]
        self._row_of = np.full(dataset.meta.total_frames, -1, dtype=np.int64)
        self._row_of[index] = np.arange(len(index))
        episodes = dataset.meta.episodes
        self._bounds = {
            int(e): (int(s), int(t))
            for e, s, t in zip(
                episodes["episode_index"],
                episodes["dataset_from_index"],
                episodes["dataset_to_index"],
                strict=True,
            )
        }
        self._tasks = list(dataset.meta.tasks.index)
        self._delta_indices = delta_indices(dataset)
        self._uint8 = returns_uint8(dataset)
        self._frames: dict[str, np.ndarray] | None = None  # opened lazily, once per process

    def __len__(self) -> int:
        return len(self._columns["index"])

    def __getattr__(self, name: str):
        if name == "dataset":  # not set yet (unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.dataset, name)

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_frames": None}

    def __getitems__(self, indices: list[int]) -> list[dict]:
        """A DataLoader's batch (LeRobot 0.7's dataset answers these itself: without this, the batch would
        come from the wrapped dataset's videos)."""
        return [self[idx] for idx in indices]

    def _camera(self, key: str) -> np.ndarray:
        if self._frames is None:
            self._frames = {k: np.load(self.cache_dir / f"{k}.npy", mmap_mode="r") for k in self.video_keys}
        return self._frames[key]

    def __getitem__(self, idx: int) -> dict:
        # numpy, then torch.from_numpy: a torch op in a 2-thread main process (DataLoader num_workers=0)
        # waits on its second thread.
        item = {key: column[idx] for key, column in self._columns.items()}
        now = int(item["index"])
        start, end = self._bounds[int(item["episode_index"])]
        frame_rows = {key: np.array([now]) for key in self.video_keys}
        for key, deltas in (self._delta_indices or {}).items():
            if key not in frame_rows and key not in self._columns:
                continue  # a camera this item does not carry
            wanted = now + np.asarray(deltas)
            item[f"{key}_is_pad"] = (wanted < start) | (wanted >= end)
            clamped = np.clip(wanted, start, end - 1)
            if key in frame_rows:
                frame_rows[key] = clamped
            else:
                item[key] = self._columns[key][self._row_of[clamped]]
        item = {key: torch.from_numpy(np.asarray(value)) for key, value in item.items()}
        for key, rows in frame_rows.items():
            frames = self._camera(key)[rows]
            if not self._uint8:
                frames = np.divide(frames, np.float32(255), dtype=np.float32)  # LeRobot's u / 255
            item[key] = torch.from_numpy(np.ascontiguousarray(frames)).squeeze(0)  # (3, S, S) or (T, 3, S, S)
        item["task"] = self._tasks[int(item["task_index"])]
        return item
