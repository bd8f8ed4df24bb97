"""Held-out episodes of a converted dataset, addressed by trial number and read through LeRobot.

Vectors come from the episode's parquet rows; camera frames are decoded by LeRobot's own video
reader in chunks (one decoder call per chunk, not per frame), as uint8 HWC arrays: the form a robot
hands to `predict_action` at deployment.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from lerobot_dvrk.core.lerobot_compat.datasets import LeRobotDataset, decode_episode_frames
from lerobot_dvrk.core.schema import ACTION, SETPOINT, STATE
from lerobot_dvrk.core.trials import authors_split
from lerobot_dvrk_conversion.dataset_trials import trial_episodes

FRAME_CHUNK = 32
"""Frames decoded per call: one decode of a whole trial's camera would hold all its frames as floats."""


class ReplayDataset:
    """A converted d-lfd dataset on disk, its episodes looked up by trial (`dataset_trials`: also in a
    dataset that LeRobot's dataset tools have edited).

    The LeRobotDataset is opened once and loaded episodes are kept: opening one costs seconds (its
    meta/episodes table has hundreds of stats columns), and an evaluation replays every held-out
    trial once per camera and per policy.
    """

    def __init__(self, root: str | Path, repo_id: str | None = None, video_backend: str | None = None):
        self.root = Path(root)
        if not (self.root / "meta" / "info.json").is_file():
            raise FileNotFoundError(f"{self.root}: not a LeRobot dataset (meta/info.json missing)")
        self.repo_id = repo_id or f"local/{self.root.name}"
        self.dataset = LeRobotDataset(self.repo_id, root=self.root, video_backend=video_backend)
        self.meta = self.dataset.meta
        self._loaded: dict[int, ReplayEpisode] = {}
        if SETPOINT not in self.meta.features:
            raise ValueError(
                f"{self.root}: no '{SETPOINT}' feature: converted before lerobot-dvrk's dataset schema 2; "
                "convert the raw trials again with `lerobot-dvrk convert`"
            )
        self.episode_of_trial = trial_episodes(self.root)
        self.split_of_trial = {trial: authors_split(trial) for trial in self.episode_of_trial}

    @property
    def trials(self) -> list[int]:
        return sorted(self.episode_of_trial)

    def test_trials(self) -> list[int]:
        """Trials the dataset marks as the authors' test split (51-60); empty for the 30 public trials."""
        return sorted(t for t, s in self.split_of_trial.items() if s == "test")

    def episode_indices(self, trials: list[int]) -> list[int]:
        missing = [t for t in trials if t not in self.episode_of_trial]
        if missing:
            raise ValueError(
                f"{self.root}: no episode for trial(s) {missing}; the dataset holds trials {self.trials}"
            )
        return [self.episode_of_trial[t] for t in trials]

    def length(self, trial: int) -> int:
        """Number of recorded steps (frames) of a trial."""
        return int(self.meta.episodes[self.episode_indices([trial])[0]]["length"])

    def load(self, trial: int) -> ReplayEpisode:
        if trial not in self._loaded:
            self._loaded[trial] = self._read(trial)
        return self._loaded[trial]

    def _read(self, trial: int) -> ReplayEpisode:
        episode_index = self.episode_indices([trial])[0]
        row = self.meta.episodes[episode_index]
        rows = self.dataset.hf_dataset.with_format("numpy")[
            row["dataset_from_index"] : row["dataset_to_index"]
        ]
        if not np.all(rows["episode_index"] == episode_index):
            raise ValueError(
                f"{self.root}: rows of trial {trial} (episode {episode_index}) are not contiguous"
            )
        n = len(rows["timestamp"])
        vectors = {  # (T, d) also for a 1-d feature, which LeRobot keeps as plain numbers
            key: np.asarray(rows[key], dtype=np.float32).reshape(n, -1)
            for key, ft in self.meta.features.items()
            if ft["dtype"] not in ("video", "image", "string") and key.startswith(("observation.", ACTION))
        }
        return ReplayEpisode(
            trial=trial,
            episode_index=episode_index,
            vectors=vectors,
            timestamps=np.asarray(rows["timestamp"], dtype=np.float64),
            video_keys=tuple(self.meta.video_keys),
            _dataset=self.dataset,
        )


@dataclass
class ReplayEpisode:
    trial: int
    episode_index: int
    vectors: dict[str, np.ndarray]
    """Every non-video feature of the episode, (T, d) float32: state, action, calibration, ..."""
    timestamps: np.ndarray
    video_keys: tuple[str, ...]
    _dataset: LeRobotDataset

    def __len__(self) -> int:
        return len(self.timestamps)

    @property
    def states(self) -> np.ndarray:
        return self.vectors[STATE].astype(np.float64)

    @property
    def commands(self) -> np.ndarray:
        return self.vectors[ACTION].astype(np.float64)

    @property
    def setpoints(self) -> np.ndarray:
        """Arm 2's setpoint in force at each step: the command issued one step earlier."""
        return self.vectors[SETPOINT].astype(np.float64)

    def iter_frames(self, video_key: str, chunk: int = FRAME_CHUNK) -> Iterator[np.ndarray]:
        """The episode's frames of one camera in order, each (H, W, 3) uint8."""
        if video_key not in self.video_keys:
            raise KeyError(
                f"trial {self.trial}: no video feature {video_key!r}; the dataset has {list(self.video_keys)}"
            )
        for start in range(0, len(self), chunk):
            stamps = self.timestamps[start : start + chunk].tolist()
            frames = decode_episode_frames(self._dataset, self.episode_index, video_key, stamps)
            hwc = (frames * 255.0).round().clamp(0, 255).to(torch.uint8).permute(0, 2, 3, 1).numpy()
            yield from hwc
