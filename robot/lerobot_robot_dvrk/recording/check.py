"""Checks of a rewritten recording, read back through LeRobot: what a merge with a conversion and a
training run rely on."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lerobot_dvrk.core.lerobot_compat.datasets import LeRobotDataset
from lerobot_dvrk.core.schema import (
    ACTION,
    ARM1_POSE,
    ARM1_SETPOINT,
    FPS,
    IMAGE_KEYS,
    NOT_A_TRIAL,
    SETPOINT,
    SOURCE_TRIAL,
    STATE,
    dataset_features,
)

QUATERNION_TOLERANCE = 1e-5


def features_differences(found: dict, expected: dict) -> list[str]:
    """How `found` differs from `expected` in keys, dtypes, shapes and names (a video's `info` aside)."""
    problems = []
    for key in sorted(set(expected) - set(found)):
        problems.append(f"missing feature {key}")
    for key in sorted(set(found) - set(expected) - _LEROBOT_DEFAULTS):
        problems.append(f"unexpected feature {key}")
    for key in sorted(set(expected) & set(found)):
        a, b = found[key], expected[key]
        for field in ("dtype", "shape", "names"):
            if _norm(a.get(field)) != _norm(b.get(field)):
                problems.append(f"{key}: {field} {a.get(field)} instead of {b.get(field)}")
    return problems


_LEROBOT_DEFAULTS = {"timestamp", "frame_index", "episode_index", "index", "task_index"}


def _norm(value):
    return list(value) if isinstance(value, (list, tuple)) else value


def check_rewritten(root: Path, repo_id: str | None = None) -> list[str]:
    """The problems of the rewritten recording at `root` (none: it has the release's features, loads,
    every episode's frames decode, its quaternions are unit and `source.trial` is NOT_A_TRIAL)."""
    root = Path(root)
    dataset = LeRobotDataset(repo_id or f"local/{root.name}", root=root)
    problems = features_differences(dataset.meta.features, dataset_features())
    if dataset.meta.fps != FPS:
        problems.append(f"fps {dataset.meta.fps} instead of {FPS}")
    rows = dataset.hf_dataset.with_format("numpy")[:]
    for key in (STATE, ACTION, SETPOINT, ARM1_POSE, ARM1_SETPOINT):
        norms = np.linalg.norm(np.asarray(rows[key], dtype=np.float64)[:, 3:], axis=1)
        worst = float(np.max(np.abs(norms - 1.0))) if len(norms) else 0.0
        if worst > QUATERNION_TOLERANCE:
            problems.append(f"{key}: a quaternion of norm {1 + worst:.6f}")
    trials = set(np.asarray(rows[SOURCE_TRIAL]).reshape(-1).tolist())
    if trials - {NOT_A_TRIAL}:
        problems.append(f"{SOURCE_TRIAL} holds {sorted(trials)}, not only {NOT_A_TRIAL}")
    episodes = dataset.meta.episodes
    for e in range(dataset.meta.total_episodes):
        start, stop = int(episodes[e]["dataset_from_index"]), int(episodes[e]["dataset_to_index"])
        frames = np.asarray(rows["frame_index"][start:stop])
        if stop <= start or not np.array_equal(frames, np.arange(stop - start)):
            problems.append(f"episode {e}: frame indices are not 0..{stop - start - 1}")
            continue
        stamps = np.asarray(rows["timestamp"][start:stop], dtype=np.float64)
        if not np.allclose(stamps, frames / FPS, atol=1e-4):
            problems.append(f"episode {e}: timestamps are not frame_index / {FPS}")
        for index in (start, stop - 1):
            item = dataset[index]
            for key in IMAGE_KEYS:
                if tuple(item[key].shape) != (3, *dataset_features()[key]["shape"][:2]):
                    problems.append(f"episode {e}: {key} decodes to {tuple(item[key].shape)}")
    return problems
