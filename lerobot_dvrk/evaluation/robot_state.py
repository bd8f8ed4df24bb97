"""A dvrk robot's merged state, split into what the dvrk policies read, at deployment.

LeRobot's rollout hands a policy one `observation.state`: every `*.pos` float of the robot in its
order (lerobot_robot_dvrk.features): arm 2's pose, then `schema.ENVIRONMENT_STATE` (the setpoints, the
flag, arm 1's pose and setpoint), then the joints. This step, put first in a policy's preprocessor,
keeps the pose as `observation.state` and hands the next values on as `observation.environment_state`,
which the dvrk policies' own preprocessor unpacks into the setpoint features they read.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from lerobot_dvrk.core.lerobot_compat.policies import (
    OBS_ENV_STATE,
    OBS_STATE,
    ObservationProcessorStep,
    PipelineFeatureType,
    PolicyFeature,
)
from lerobot_dvrk.core.schema import ENVIRONMENT_STATE_WIDTH, POSE_NAMES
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
