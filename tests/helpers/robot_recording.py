"""A converted trial recorded the way lerobot-record records the dvrk robot, without ROS.

The robot's own observation and action features go through LeRobot's recording path
(`record_features`, `dataset_frame`, `add_frame`, `save_episode`): the dataset a lab gets from
`lerobot-record --robot.type=dvrk --teleop.type=dvrk_mtm`, holding the trial's values.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lerobot_dvrk.core.lerobot_compat.datasets import LeRobotDataset
from lerobot_dvrk.core.lerobot_compat.recordings import create_recording, dataset_frame, record_features
from lerobot_dvrk.core.schema import ACTION, FPS, ROBOT_TYPE, TASK
from lerobot_robot_dvrk import Dvrk, DvrkConfig
from lerobot_robot_dvrk.features import ACTION_KEYS, observed_features, robot_keys
from lerobot_robot_dvrk.sim.trial import load_trial


def trial_rows(root: Path, episode: int) -> dict[str, np.ndarray]:
    """Every column of one episode of a converted dataset, (T, d)."""
    dataset = LeRobotDataset(f"local/{root.name}", root=root)
    row = dataset.meta.episodes[episode]
    data = dataset.hf_dataset.with_format("numpy")[row["dataset_from_index"] : row["dataset_to_index"]]
    n = len(data["timestamp"])
    return {k: np.asarray(v).reshape(n, -1) for k, v in data.items()}


def record_trials_offline(dataset_root: Path, episodes: list[int], out: Path, vcodec: str = "h264") -> Path:
    """A recording at `out`, one episode per converted episode, as the dvrk robot observes them."""
    robot = Dvrk(DvrkConfig())
    features = record_features(robot.observation_features, robot.action_features)
    recording = create_recording("local/" + out.name, FPS, features, out, ROBOT_TYPE, vcodec)
    for episode in episodes:
        rows = trial_rows(dataset_root, episode)
        frames = load_trial(dataset_root, episode=episode).frames
        for t in range(len(rows["timestamp"])):
            observation = {
                key: float(value)
                for feature in observed_features(with_joints=True)
                for key, value in zip(robot_keys(feature), rows[feature][t], strict=True)
            }
            observation.update({camera: frames[camera][t] for camera in frames})
            action = {key: float(v) for key, v in zip(ACTION_KEYS, rows[ACTION][t], strict=True)}
            recording.add_frame(dataset_frame(recording.features, observation, action, TASK))
        recording.save_episode()
    recording.finalize()
    return out
