"""The ROS path of the closed loop (`--ros`): each recorded frame is matched to the trial sample it shows,
and the policy is warmed up before the robot connects, then reset."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lerobot_dvrk.core.lerobot_compat.runtime import load_pretrained_policy, predict_action
from lerobot_dvrk.core.schema import CAMERAS, ROBOT_TYPE, TASK, VIDEO_HEIGHT, VIDEO_WIDTH, image_key
from lerobot_dvrk.evaluation.closed_loop_ros import RosClosedLoopError, lockstep_frames
from lerobot_dvrk.evaluation.robot_state import still_observation, warm_up
from lerobot_robot_dvrk.features import state_keys


def robot_dataset_features() -> dict[str, dict]:
    """The dataset features lerobot-rollout builds from the dvrk robot's observation."""
    keys = state_keys(with_joints=True)
    features = {"observation.state": {"dtype": "float32", "shape": (len(keys),), "names": keys}}
    for camera in CAMERAS:
        features[image_key(camera)] = {"dtype": "video", "shape": (VIDEO_HEIGHT, VIDEO_WIDTH, 3)}
    return features


def test_warm_up_leaves_the_policy_as_freshly_loaded(lstm_checkpoint):
    features = robot_dataset_features()
    observation = still_observation(features)
    qw = [i for i, name in enumerate(features["observation.state"]["names"]) if name.endswith("qw.pos")]
    assert len(qw) == 4 and observation["observation.state"][qw].tolist() == [1.0] * 4
    observation["observation.state"][:3] = [-0.02, 0.08, -0.19]

    def first_action(warm: bool) -> torch.Tensor:
        policy, pre, post = load_pretrained_policy(lstm_checkpoint)
        from lerobot_dvrk.evaluation.robot_state import SplitRobotStateStep

        pre.steps = [SplitRobotStateStep(), *pre.steps]
        if warm:
            warm_up(policy, pre, post, features, TASK)
        return predict_action(dict(observation), policy, pre, post, TASK, ROBOT_TYPE)

    torch.testing.assert_close(first_action(warm=True), first_action(warm=False))


def test_lockstep_frames_map_each_frame_to_its_sample():
    trial = np.arange(5 * 7, dtype=np.float64).reshape(5, 7)
    frames, repeated = lockstep_frames(trial[[0, 1, 1, 2, 3, 4, 4, 4]], trial)
    assert frames == [0, 1, 3, 4, 5] and repeated == 1  # the held last sample is not a repeat
    with pytest.raises(RosClosedLoopError, match="frame 2 shows no trial sample after 1"):
        lockstep_frames(trial[[0, 1, 3]], trial)
