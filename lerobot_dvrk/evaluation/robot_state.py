"""A dvrk robot's merged state, split into what the dvrk policies read, at deployment.

LeRobot's rollout hands a policy one `observation.state`: every `*.pos` float of the robot in its
order (lerobot_robot_dvrk.features): arm 2's pose, then `schema.ENVIRONMENT_STATE` (the setpoints, the
flag, arm 1's pose and setpoint), then the joints. This step, put first in a policy's preprocessor,
keeps the pose as `observation.state` and hands the next values on as `observation.environment_state`,
which the dvrk policies' own preprocessor unpacks into the setpoint features they read.

`warm_up` runs a policy on a still observation of the robot's form before the robot connects: its first
inference (memory, kernels, lazily built layers) costs many times a later one, and a first command that
late is refused by the robot's late-action limit (2 periods by default).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lerobot_dvrk.core.lerobot_compat.policies import (
    OBS_ENV_STATE,
    OBS_STATE,
    ObservationProcessorStep,
    PipelineFeatureType,
    PolicyFeature,
)
from lerobot_dvrk.core.lerobot_compat.runtime import predict_action
from lerobot_dvrk.core.schema import ENVIRONMENT_STATE_WIDTH, POSE_NAMES, ROBOT_TYPE
from lerobot_robot_dvrk.features import state_keys

POSE_WIDTH = len(POSE_NAMES)
ROBOT_STATE_WIDTHS = frozenset(len(state_keys(with_joints)) for with_joints in (False, True))
"""The widths of a dvrk robot's merged state: with and without the joints."""


@dataclass
class SplitRobotStateStep(ObservationProcessorStep):
    """A dvrk robot's merged observation.state -> the pose, and the packed environment state after it.

    Any other observation passes unchanged (a state of the pose's width, a dataset's item)."""

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        state = observation.get(OBS_STATE)
        if state is None or state.shape[-1] not in ROBOT_STATE_WIDTHS:
            return observation
        observation[OBS_STATE] = state[..., :POSE_WIDTH]
        observation.setdefault(OBS_ENV_STATE, state[..., POSE_WIDTH : POSE_WIDTH + ENVIRONMENT_STATE_WIDTH])
        return observation

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


WARM_UP_STEPS = 2
"""Inferences before the first observation: the first builds what is built lazily, the second runs as
every later one does."""


def still_observation(dataset_features: dict[str, dict]) -> dict[str, np.ndarray]:
    """An observation in the form lerobot-rollout hands a policy (its dataset frame): every camera black,
    every float 0 but the quaternions' w (a unit rotation)."""
    observation = {}
    for key, feature in dataset_features.items():
        if not key.startswith("observation."):
            continue
        if feature["dtype"] in ("video", "image"):
            observation[key] = np.zeros(feature["shape"], dtype=np.uint8)
        else:
            names = feature.get("names") or []
            values = np.zeros(feature["shape"], dtype=np.float32)
            values[[i for i, name in enumerate(names) if str(name).endswith("qw.pos")]] = 1.0
            observation[key] = values
    return observation


def warm_up(policy, preprocessor, postprocessor, dataset_features: dict[str, dict], task: str) -> None:
    """WARM_UP_STEPS inferences on a still observation, then everything reset as at an episode's start."""
    observation = still_observation(dataset_features)
    for _ in range(WARM_UP_STEPS):
        predict_action(observation, policy, preprocessor, postprocessor, task, ROBOT_TYPE)
    policy.reset()
    for pipeline in (preprocessor, postprocessor):
        pipeline.reset()
