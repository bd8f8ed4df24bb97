"""LeRobot's recording path and metadata API, for the dvrk robot's recordings.

- `record_features`, `create_recording`, `dataset_frame`: what lerobot-record does with a robot's
  features and observations (the tests record through them as lerobot-record would);
- `EpisodeWriter`, `vector_stats`, `hf_features`: a recording's metadata written again by
  `LeRobotDatasetMetadata` itself (episodes, stats, tasks) when it is rewritten with the release's
  features, so that what LeRobot reads is what LeRobot wrote.

The same calls in every supported release; the classes and helpers moved module in 0.6.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from lerobot.datasets.compute_stats import compute_episode_stats

try:  # LeRobot >= 0.6
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
except ImportError:  # 0.4.4
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata
from lerobot.datasets.lerobot_dataset import LeRobotDataset

try:
    from lerobot.datasets.feature_utils import get_hf_features_from_features
except ImportError:
    from lerobot.datasets.utils import get_hf_features_from_features
try:  # LeRobot >= 0.6
    from lerobot.utils.feature_utils import build_dataset_frame, combine_feature_dicts, hw_to_dataset_features
except ImportError:  # 0.4.4
    from lerobot.datasets.utils import build_dataset_frame, combine_feature_dicts, hw_to_dataset_features

__all__ = [
    "EpisodeWriter",
    "create_recording",
    "dataset_frame",
    "hf_features",
    "record_features",
    "vector_stats",
]


def record_features(observation_features: dict, action_features: dict) -> dict:
    """The dataset features lerobot-record makes of a robot's (with its default, identity processors):
    every float merged into one `observation.state` / `action`, each camera a video."""
    return combine_feature_dicts(
        hw_to_dataset_features(action_features, "action", True),
        hw_to_dataset_features(observation_features, "observation", True),
    )


def dataset_frame(features: dict, observation: dict, action: dict, task: str) -> dict:
    """One frame as lerobot-record adds it: the robot's observation and the teleoperator's action."""
    return {
        **build_dataset_frame(features, observation, "observation"),
        **build_dataset_frame(features, action, "action"),
        "task": task,
    }


def create_recording(repo_id: str, fps: int, features: dict, root: Path, robot_type: str, vcodec: str):
    """An empty dataset to record into (`add_frame`, `save_episode`, `finalize`), videos in `vcodec`."""
    try:
        from lerobot.configs.video import RGBEncoderConfig
    except ImportError:  # 0.4.4
        codec = {"vcodec": vcodec}
    else:
        codec = {"rgb_encoder": RGBEncoderConfig(vcodec=vcodec)}
    return LeRobotDataset.create(
        repo_id, fps=fps, features=features, root=root, robot_type=robot_type, use_videos=True, **codec
    )


def vector_stats(vectors: dict[str, np.ndarray], features: dict[str, dict]) -> dict[str, dict]:
    """LeRobot's per-episode stats of the (T, d) vectors, as its `save_episode` computes them."""
    return compute_episode_stats(vectors, {key: features[key] for key in vectors})


def hf_features(features: dict[str, dict]):
    """The `datasets.Features` of a dataset's parquet rows (LeRobot's default columns included)."""
    return get_hf_features_from_features(features)


class EpisodeWriter:
    """A new dataset's metadata at `root`, one episode at a time, through LeRobot's own metadata class."""

    def __init__(self, repo_id: str, fps: int, features: dict, robot_type: str, root: Path):
        self.meta = LeRobotDatasetMetadata.create(
            repo_id=repo_id, fps=fps, features=features, robot_type=robot_type, root=root, use_videos=True
        )

    @property
    def features(self) -> dict:
        return self.meta.features

    def add(self, index: int, length: int, tasks: list[str], stats: dict, columns: dict) -> None:
        """Record episode `index`: its tasks, stats and `columns` (where its data and videos are)."""
        self.meta.save_episode_tasks(tasks)
        self.meta.save_episode(index, length, tasks, stats, columns)

    def close(self) -> None:
        """Write what LeRobot buffers (episode rows) to disk."""
        self.meta._close_writer()
