"""What the cross-version tests run in the other LeRobot's venv (and in this one): read converted
datasets, or the actions of checkpoints, through the installed LeRobot and save what was read.

    python tests/helpers/cross_version.py JOBS.json

JOBS.json is a list of {"what": "dataset", "root", "repo_id", "out"} and
{"what": "actions", "checkpoint", "root", "repo_id", "out"}; each job writes its `out` .npz.
`dataset` saves what LeRobotDataset reads: every column of every frame, every camera's frames decoded
by its own reader (uint8: LeRobot's float frames are the decoded bytes / 255), every column of the
episodes metadata and a few whole items; `actions` saves the actions a checkpoint gives, loaded as
lerobot-eval loads it (a chunking policy's relative-action anchor held as lerobot-eval 0.7 holds it),
for the first frames of episode 0 fed one control step at a time, or the message of the
CheckpointVersionError that refused it. Each file records the LeRobot that read it.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch

STEPS = 12
"""Control steps fed to a checkpoint (dvrk_lstm's window is 4: the rolling window is exercised)."""


def read_dataset(root: str, repo_id: str) -> dict[str, np.ndarray]:
    """What LeRobot reads of a dataset: every column of every frame, every frame of every camera, the
    episodes metadata, and whole items (the training path) at each episode's start, middle and end."""
    from lerobot_dvrk.core.lerobot_compat.datasets import LeRobotDataset, decode_episode_frames

    dataset = LeRobotDataset(repo_id, root=root)
    out: dict[str, np.ndarray] = {}
    columns = dataset.hf_dataset.with_format("numpy")[:]
    for key, values in columns.items():
        out[f"columns/{key}"] = np.asarray(values)
    episodes = dataset.meta.episodes
    for column in episodes.column_names:
        values = episodes[column]
        out[f"episodes/{column}"] = np.asarray(
            [json.dumps(v) if isinstance(v, list | dict) else v for v in values]
        )
    samples = []
    for episode, start, end in zip(
        episodes["episode_index"], episodes["dataset_from_index"], episodes["dataset_to_index"], strict=True
    ):
        timestamps = columns["timestamp"][start:end].tolist()
        for key in dataset.meta.video_keys:
            frames = decode_episode_frames(dataset, episode, key, timestamps)
            out.setdefault(f"frames/{key}", []).append(_bytes(frames))
        samples += [start, (start + end) // 2, end - 1]
    for key in dataset.meta.video_keys:
        out[f"frames/{key}"] = np.concatenate(out[f"frames/{key}"])
    items = [dataset[i] for i in samples]
    for key in items[0]:
        values = [item[key] for item in items]
        if key in dataset.meta.video_keys:
            out[f"items/{key}"] = np.stack([_bytes(v) for v in values])
        elif isinstance(values[0], torch.Tensor):
            out[f"items/{key}"] = torch.stack(values).numpy()
        else:
            out[f"items/{key}"] = np.asarray(values)
    return out


def _bytes(frames: torch.Tensor) -> np.ndarray:
    """LeRobot's float frames (decoded bytes / 255) as the bytes."""
    return frames.mul(255).round().to(torch.uint8).numpy()


def policy_actions(checkpoint: str, root: str, repo_id: str) -> dict[str, np.ndarray]:
    from lerobot_dvrk.core.lerobot_compat.datasets import LeRobotDataset
    from lerobot_dvrk.core.lerobot_compat.runtime import load_pretrained_policy
    from lerobot_policy_dvrk import bind_chunk_anchor

    policy, pre, post = load_pretrained_policy(checkpoint)
    bind_chunk_anchor(policy, pre)  # a relative-action chunking policy serves its chunks from one anchor
    torch.manual_seed(0)  # after loading, whose draws may differ by release: Diffusion samples the same noise
    dataset = LeRobotDataset(repo_id, root=root)
    policy.reset()
    actions = []
    with torch.no_grad():
        for index in range(STEPS):
            # What a robot hands over: every observation vector (a preprocessor step may read some that
            # are not the policy's inputs), and the cameras the policy reads.
            item = {
                k: v
                for k, v in dataset[index].items()
                if k in policy.config.input_features or (k.startswith("observation.") and v.ndim == 1)
            }
            actions.append(post(policy.select_action(pre(item)))[0].numpy())
    return {"actions": np.stack(actions)}


def run_job(job: dict) -> None:
    from lerobot_dvrk.core.lerobot_compat import LEROBOT_VERSION
    from lerobot_dvrk.core.lerobot_compat.runtime import CheckpointVersionError

    if job["what"] == "dataset":
        arrays = read_dataset(job["root"], job["repo_id"])
    else:
        try:
            arrays = policy_actions(job["checkpoint"], job["root"], job["repo_id"])
        except CheckpointVersionError as error:
            arrays = {"error": np.asarray(str(error))}
    np.savez(Path(job["out"]), lerobot_version=np.asarray(str(LEROBOT_VERSION)), **arrays)


def main(argv: list[str]) -> int:
    torch.set_num_threads(1)
    for job in json.loads(Path(argv[0]).read_text()):
        run_job(job)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
