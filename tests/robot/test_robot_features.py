"""The robot's keys: the merged state LeRobot records is the dataset's state then its environment state,
the action keys are no observation's, and a policy's preprocessor gets the pose and the setpoints back."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lerobot_dvrk.core.lerobot_compat.policies import OBS_ENV_STATE, OBS_STATE
from lerobot_dvrk.core.lerobot_compat.recordings import record_features
from lerobot_dvrk.core.schema import ENVIRONMENT_STATE, ENVIRONMENT_STATE_WIDTH, dataset_features
from lerobot_dvrk.evaluation.robot_state import SplitRobotStateStep
from lerobot_robot_dvrk import Dvrk, DvrkConfig
from lerobot_robot_dvrk.features import (
    ACTION_KEYS,
    dataset_vectors,
    observed_features,
    robot_keys,
    state_keys,
)


@pytest.mark.parametrize("joints", [False, True])
def test_lerobots_merged_state_is_the_pose_then_the_environment_state(joints):
    robot = Dvrk(DvrkConfig(read_joints=joints))
    features = record_features(robot.observation_features, robot.action_features)
    names = features["observation.state"]["names"]
    assert names == state_keys(joints)
    layout = [(OBS_STATE, 7), *ENVIRONMENT_STATE]
    start = 0
    for key, width in layout:
        assert names[start : start + width] == robot_keys(key), key
        start += width
    assert all(name.endswith(".pos") for name in names)  # lerobot-rollout keeps only *.pos / *.vel
    assert features["action"]["names"] == list(ACTION_KEYS)
    assert not set(ACTION_KEYS) & set(robot.observation_features)
    images = {k for k, v in features.items() if v["dtype"] == "video"}
    assert images == {k for k, v in dataset_features().items() if v["dtype"] == "video"}


def test_a_merged_state_splits_back_into_the_dataset_features_by_name():
    names = state_keys(with_joints=True)
    state = np.arange(3 * len(names), dtype=np.float32).reshape(3, -1)
    order = np.random.default_rng(0).permutation(len(names))
    vectors = dataset_vectors(state[:, order], [names[i] for i in order])
    start = 0
    for feature in observed_features(with_joints=True):
        width = dataset_features()[feature]["shape"][0]
        np.testing.assert_array_equal(vectors[feature], state[:, start : start + width])
        start += width


@pytest.mark.parametrize("joints", [False, True])
def test_the_split_step_gives_a_policy_the_pose_and_its_packed_setpoints(joints):
    width = len(state_keys(joints))
    state = torch.arange(width, dtype=torch.float32).unsqueeze(0)
    out = SplitRobotStateStep().observation({OBS_STATE: state})
    assert torch.equal(out[OBS_STATE], state[:, :7])
    assert torch.equal(out[OBS_ENV_STATE], state[:, 7 : 7 + ENVIRONMENT_STATE_WIDTH])


def test_the_split_step_leaves_any_other_observation_alone():
    state = torch.zeros(1, 7)
    assert SplitRobotStateStep().observation({OBS_STATE: state})[OBS_STATE] is state


def test_an_action_is_taken_under_the_robots_keys_or_the_datasets_names_and_nothing_else():
    from lerobot_dvrk.core.schema import POSE_NAMES
    from lerobot_robot_dvrk.features import action_pose

    pose = np.arange(7.0)
    assert action_pose(dict(zip(ACTION_KEYS, pose, strict=True))).tolist() == pose.tolist()
    assert action_pose(dict(zip(POSE_NAMES, pose, strict=True))).tolist() == pose.tolist()  # lerobot-replay
    observed = dict.fromkeys(state_keys(with_joints=True), 0.0)  # what return-to-initial-position sends
    with pytest.raises(ValueError, match="exactly the keys"):
        action_pose(observed)
    with pytest.raises(ValueError, match="lacks"):
        action_pose(dict(zip(ACTION_KEYS[:6], pose, strict=False)))
