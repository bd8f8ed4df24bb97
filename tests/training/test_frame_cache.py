"""The frame cache serves LeRobotDataset's items: same keys, windows, padding, vectors; resized images."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from lerobot_dvrk.core.lerobot_compat.datasets import LeRobotDataset
from lerobot_dvrk.core.lerobot_compat.policies import PreTrainedConfig
from lerobot_dvrk.core.schema import ACTION, IMAGE_KEYS, STATE
from lerobot_dvrk.training.cached_train import frame_cache_wrapper, frame_size
from lerobot_dvrk.training.frame_cache import MANIFEST, FrameCachedDataset, ensure_frame_cache

REPO = "local/dvrk_synthetic"
SIZE = 24
WINDOW = {
    STATE: [-0.12, -0.08, -0.04, 0.0],
    ACTION: [-0.16, -0.12, -0.08, -0.04, 0.0],
    IMAGE_KEYS[0]: [-0.04, 0.0],
}
"""dvrk_lstm's window at 25 fps (state, previous commands), and a 2-frame window on one camera."""


@pytest.fixture(scope="module")
def cache(synthetic_dataset, tmp_path_factory):
    return ensure_frame_cache(
        REPO, synthetic_dataset, SIZE, tmp_path_factory.mktemp("frames") / "c", workers=2
    )


def _resized(frames: torch.Tensor) -> torch.Tensor:
    flat = frames.reshape(-1, *frames.shape[-3:])
    out = F.interpolate(flat, size=(SIZE, SIZE), mode="bilinear", antialias=True)
    return out.reshape(*frames.shape[:-2], SIZE, SIZE)


@pytest.mark.parametrize("episodes", [None, [1, 3]])
def test_items_match_lerobot(synthetic_dataset, cache, episodes):
    lerobot = LeRobotDataset(REPO, root=synthetic_dataset, delta_timestamps=WINDOW, episodes=episodes)
    cached = FrameCachedDataset(lerobot, cache)
    assert len(cached) == len(lerobot) and cached.num_episodes == lerobot.num_episodes
    bounds = lerobot.meta.episodes
    first = int(np.searchsorted(np.asarray(lerobot.hf_dataset["index"]), bounds["dataset_from_index"][-1]))
    for idx in (0, 1, 4, first - 1, first, len(lerobot) - 1):  # episode starts/ends: padded windows
        want, got = lerobot[idx], cached[idx]
        assert set(got) == set(want)
        for key, value in want.items():
            if key == "task":
                assert got[key] == value
            elif key in IMAGE_KEYS:
                assert got[key].shape == (*value.shape[:-2], SIZE, SIZE) and got[key].dtype == torch.float32
                assert (got[key] - _resized(value)).abs().max() <= 0.5 / 255 + 1e-6, (idx, key)
            else:
                assert got[key].dtype == value.dtype and torch.equal(got[key], value), (idx, key)
    assert cached[0][f"{STATE}_is_pad"].tolist() == [True, True, True, False]


def test_loads_in_dataloader_workers(synthetic_dataset, cache):
    lerobot = LeRobotDataset(REPO, root=synthetic_dataset, delta_timestamps=WINDOW)
    loader = torch.utils.data.DataLoader(FrameCachedDataset(lerobot, cache), batch_size=4, num_workers=1)
    batch = next(iter(loader))
    assert batch[IMAGE_KEYS[0]].shape == (4, 2, 3, SIZE, SIZE)
    assert batch[IMAGE_KEYS[1]].shape == (4, 3, SIZE, SIZE)
    assert torch.equal(batch["index"], torch.arange(4))


def test_cache_is_reused_and_rebuilt_when_the_dataset_changes(synthetic_dataset, cache, tmp_path):
    built = json.loads((cache / MANIFEST).read_text())
    assert ensure_frame_cache(REPO, synthetic_dataset, SIZE, cache) == cache
    assert json.loads((cache / MANIFEST).read_text()) == built
    stale = tmp_path / "stale"
    stale.mkdir()
    (stale / MANIFEST).write_text(json.dumps({**built, "dataset": {"info_sha1": "other", "videos": {}}}))
    ensure_frame_cache(REPO, synthetic_dataset, SIZE, stale, workers=1)
    rebuilt = json.loads((stale / MANIFEST).read_text())
    assert rebuilt["dataset"] == built["dataset"]
    for key in IMAGE_KEYS:
        assert np.array_equal(np.load(stale / f"{key}.npy"), np.load(cache / f"{key}.npy"))


def test_refuses_what_it_cannot_reproduce(synthetic_dataset, cache):
    lstm = PreTrainedConfig.get_choice_class("dvrk_lstm")
    assert frame_size(lstm(device="cpu")) == 96
    with pytest.raises(ValueError, match="crop_shape"):
        frame_size(lstm(device="cpu", crop_shape=(200, 200)))
    with pytest.raises(ValueError, match="no image_size"):
        frame_size(PreTrainedConfig.get_choice_class("act")(device="cpu"))
    transformed = LeRobotDataset(REPO, root=synthetic_dataset, image_transforms=lambda x: x)
    with pytest.raises(ValueError, match="image transforms"):
        FrameCachedDataset(transformed, cache)


def test_wrapper_serves_lerobot_trains_dataset_from_the_cache(synthetic_dataset, cache):
    class Cfg:
        policy = PreTrainedConfig.get_choice_class("dvrk_cnn")(device="cpu", image_size=SIZE)

        class dataset:  # noqa: N801 - the attribute names of lerobot-train's config
            repo_id, video_backend = REPO, None

    made = frame_cache_wrapper(cache)(Cfg, LeRobotDataset(REPO, root=synthetic_dataset))
    assert isinstance(made, FrameCachedDataset) and made.cache_dir == cache
    assert made[3][IMAGE_KEYS[2]].shape == (3, SIZE, SIZE)


RACE = """
import sys, time
from pathlib import Path
from lerobot_dvrk.training import frame_cache

build, build_lock = frame_cache._build, frame_cache._build_lock
root, cache, ready, go, asked = map(Path, sys.argv[1:])


def announced_lock(cache_dir):
    (asked / ready.name).touch()  # this process found no cache and now takes (or waits for) the lock
    return build_lock(cache_dir)


def build_once_both_asked(*args):
    print("building", flush=True)
    while len(list(asked.iterdir())) < 2:  # the other process is waiting for the lock meanwhile
        time.sleep(0.01)
    build(*args)


frame_cache._build, frame_cache._build_lock = build_once_both_asked, announced_lock
ready.touch()
while not go.exists():
    time.sleep(0.01)
frame_cache.ensure_frame_cache("local/dvrk_synthetic", root, 16, cache, workers=1)
"""


@pytest.mark.slow
def test_processes_asking_at_once_build_the_cache_once(synthetic_dataset, tmp_path):
    """Two processes (the ranks of a multi-process run, runs started together) ask for a missing cache
    at the same moment: one builds it while the other waits, then both use it."""
    cache, go, asked = tmp_path / "cache", tmp_path / "go", tmp_path / "asked"
    asked.mkdir()
    args = [str(synthetic_dataset), str(cache)]
    processes = [
        subprocess.Popen(
            [sys.executable, "-c", RACE, *args, str(tmp_path / f"r{i}"), str(go), str(asked)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(2)
    ]
    deadline = time.monotonic() + 300
    while not all((tmp_path / f"r{i}").exists() for i in range(2)) and time.monotonic() < deadline:
        time.sleep(0.05)
    go.touch()
    outputs = [p.communicate(timeout=300) for p in processes]
    for process, (_, stderr) in zip(processes, outputs, strict=True):
        assert process.returncode == 0, stderr[-3000:]
    assert sorted(path.name for path in asked.iterdir()) == ["r0", "r1"]  # both found it missing
    assert sum(stdout.count("building") for stdout, _ in outputs) == 1
    manifest = json.loads((cache / MANIFEST).read_text())
    for key in manifest["video_keys"]:
        assert np.load(cache / f"{key}.npy", mmap_mode="r").shape == (manifest["total_frames"], 3, 16, 16)
