"""One episode of a converted dataset, as the simulated dVRK replays it: poses, commands, joints, frames.

Read through LeRobot's own dataset reader; every camera's frames are decoded once, up front, as uint8
(so that serving them costs no decoding).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from lerobot_dvrk.core.lerobot_compat.datasets import LeRobotDataset, decode_episode_frames
from lerobot_dvrk.core.schema import (
    ACTION,
    ARM1_POSE,
    CAMERAS,
    FPS,
    SOURCE_TRIAL,
    STATE,
    image_key,
)
from lerobot_robot_dvrk.features import ARM1_JOINTS, ARM2_JOINTS

ARM1_COMMAND = "command.arm1.pose"
FRAME_CHUNK = 32


@dataclass
class SimTrial:
    """What the sim serves, per sample t of one episode (all float64 except the frames)."""

    trial: int
    episode_index: int
    arm2: np.ndarray
    """(N, 7) arm 2's measured pose (the dataset's observation.state)."""
    arm2_command: np.ndarray
    """(N, 7) arm 2's command for t+1 (the dataset's action): what the MTM replays."""
    arm1: np.ndarray
    arm1_command: np.ndarray
    joints1: np.ndarray
    joints2: np.ndarray
    frames: dict[str, np.ndarray]
    """Camera -> (N, H, W, 3) uint8 RGB."""

    def __len__(self) -> int:
        return len(self.arm2)

    @property
    def duration_s(self) -> float:
        return len(self) / FPS


def load_trial(
    root: Path,
    trial: int | None = None,
    episode: int | None = None,
    repo_id: str | None = None,
    cameras: tuple[str, ...] = CAMERAS,
) -> SimTrial:
    """The episode of d-lfd `trial` (or episode index `episode`) of the converted dataset at `root`."""
    root = Path(root)
    dataset = LeRobotDataset(repo_id or f"local/{root.name}", root=root)
    features = dataset.meta.features
    missing = [k for k in (STATE, ACTION, ARM1_POSE, ARM1_COMMAND) if k not in features]
    if missing:
        raise ValueError(f"{root}: lacks {missing}: not a dataset converted by `lerobot-dvrk convert`")
    index = _episode_index(dataset, trial, episode)
    row = dataset.meta.episodes[index]
    data = dataset.hf_dataset.with_format("numpy")[row["dataset_from_index"] : row["dataset_to_index"]]
    n = len(data["timestamp"])

    def vectors(key: str, width: int) -> np.ndarray:
        if key not in features:
            return np.zeros((n, width))
        return np.asarray(data[key], dtype=np.float64).reshape(n, width)

    frames = {}
    timestamps = np.asarray(data["timestamp"], dtype=np.float64)
    for camera in cameras:
        key = image_key(camera)
        if key not in dataset.meta.video_keys:
            raise ValueError(f"{root}: no camera {key}")
        chunks = []
        for start in range(0, n, FRAME_CHUNK):
            stamps = timestamps[start : start + FRAME_CHUNK].tolist()
            decoded = decode_episode_frames(dataset, index, key, stamps)
            chunks.append((decoded * 255.0).round().clamp(0, 255).to(torch.uint8).permute(0, 2, 3, 1).numpy())
        frames[camera] = np.ascontiguousarray(np.concatenate(chunks))
    trial_number = int(np.asarray(data[SOURCE_TRIAL]).reshape(-1)[0]) if SOURCE_TRIAL in features else -1
    return SimTrial(
        trial=trial_number if trial is None else trial,
        episode_index=index,
        arm2=vectors(STATE, 7),
        arm2_command=vectors(ACTION, 7),
        arm1=vectors(ARM1_POSE, 7),
        arm1_command=vectors(ARM1_COMMAND, 7),
        joints1=vectors(ARM1_JOINTS, 6),
        joints2=vectors(ARM2_JOINTS, 6),
        frames=frames,
    )


def _episode_index(dataset: LeRobotDataset, trial: int | None, episode: int | None) -> int:
    episodes = dataset.meta.episodes
    total = len(episodes)
    if episode is not None:
        if not 0 <= episode < total:
            raise ValueError(f"no episode {episode}: the dataset has episodes 0-{total - 1}")
        return episode
    if trial is None:
        raise ValueError("give a trial number or an episode index")
    if SOURCE_TRIAL in dataset.meta.features:
        column = np.asarray(dataset.hf_dataset.with_format("numpy")[SOURCE_TRIAL]).reshape(-1)
        indices = np.asarray(dataset.hf_dataset.with_format("numpy")["episode_index"]).reshape(-1)
        found = sorted(set(indices[column == trial].tolist()))
        trials = sorted(set(column.tolist()) - {0})
    else:
        found = [
            int(e) for t, e in zip(episodes["trial"], episodes["episode_index"], strict=True) if t == trial
        ]
        trials = sorted(int(t) for t in episodes["trial"])
    if not found:
        raise ValueError(f"no episode of trial {trial}: the dataset holds trials {trials}")
    return int(found[0])
