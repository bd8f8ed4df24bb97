"""Pre/post-processors of the four policies, from LeRobot's own steps and one of this package's.

In: rename (none), unpack a gym env's `observation.environment_state` into the setpoint keys (a no-op
for a robot's or a dataset's observation, which carry those keys themselves, and for LeRobot 0.7's
envs), add a batch dimension,
move to the policy's device, mean/std-normalise the state and the action. The setpoints, arm 1's pose
and the calibration poses stay in metres: the policy only uses them relative to the state, and the
calibration is constant over the data set (std 0: normalising would amplify float noise).
Out: un-normalise the action, to CPU.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

from lerobot_dvrk.core.lerobot_compat.policies import (
    OBS_ENV_STATE,
    OBS_STATE,
    POLICY_POSTPROCESSOR_DEFAULT_NAME,
    POLICY_PREPROCESSOR_DEFAULT_NAME,
    AddBatchDimensionProcessorStep,
    DeviceProcessorStep,
    NormalizerProcessorStep,
    ObservationProcessorStep,
    PipelineFeatureType,
    PolicyAction,
    PolicyFeature,
    PolicyProcessorPipeline,
    ProcessorStepRegistry,
    RenameObservationsProcessorStep,
    UnnormalizerProcessorStep,
    policy_action_to_transition,
    transition_to_policy_action,
)
from lerobot_dvrk.core.schema import ENVIRONMENT_STATE, ENVIRONMENT_STATE_WIDTH

from .configuration_dvrk import (
    DvrkCnnConfig,
    DvrkConfig,
    DvrkGruConfig,
    DvrkLstmConfig,
    DvrkRnnConfig,
)


@ProcessorStepRegistry.register(name="dvrk_unpack_environment_state")
@dataclass
class UnpackEnvironmentStateStep(ObservationProcessorStep):
    """Split a packed `observation.environment_state` into the keys of schema.ENVIRONMENT_STATE.

    lerobot-eval before LeRobot 0.7 forwards a gym env's pixels, `agent_pos` and one
    `environment_state` vector and nothing else, so the `dvrk_replay` env packs the setpoints there
    (0.7 forwards every vector under its own key, and nothing is packed); after this step the policy
    reads the same keys from an env as from a robot or a dataset. Keys already present are kept.
    """

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        packed = observation.pop(OBS_ENV_STATE, None)
        if packed is None:
            return observation
        if packed.shape[-1] != ENVIRONMENT_STATE_WIDTH:
            raise ValueError(
                f"{OBS_ENV_STATE} has {packed.shape[-1]} values, the dvrk layout {ENVIRONMENT_STATE_WIDTH}"
            )
        start = 0
        for key, size in ENVIRONMENT_STATE:
            observation.setdefault(key, packed[..., start : start + size])
            start += size
        return observation

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


Processors = tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]


def make_dvrk_pre_post_processors(
    config: DvrkConfig, dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None
) -> Processors:
    input_steps = [
        RenameObservationsProcessorStep(rename_map={}),
        UnpackEnvironmentStateStep(),
        AddBatchDimensionProcessorStep(),
        DeviceProcessorStep(device=config.device),
        NormalizerProcessorStep(
            features={**config.input_features, **config.output_features},
            norm_map=config.normalization_mapping,
            stats=dataset_stats,
            device=config.device,
            normalize_observation_keys={OBS_STATE},
        ),
    ]
    output_steps = [
        UnnormalizerProcessorStep(
            features=config.output_features, norm_map=config.normalization_mapping, stats=dataset_stats
        ),
        DeviceProcessorStep(device="cpu"),
    ]
    return (
        PolicyProcessorPipeline[dict[str, Any], dict[str, Any]](
            steps=input_steps, name=POLICY_PREPROCESSOR_DEFAULT_NAME
        ),
        PolicyProcessorPipeline[PolicyAction, PolicyAction](
            steps=output_steps,
            name=POLICY_POSTPROCESSOR_DEFAULT_NAME,
            to_transition=policy_action_to_transition,
            to_output=transition_to_policy_action,
        ),
    )


def make_dvrk_cnn_pre_post_processors(config: DvrkCnnConfig, dataset_stats: dict | None = None) -> Processors:
    return make_dvrk_pre_post_processors(config, dataset_stats)


def make_dvrk_rnn_pre_post_processors(config: DvrkRnnConfig, dataset_stats: dict | None = None) -> Processors:
    return make_dvrk_pre_post_processors(config, dataset_stats)


def make_dvrk_gru_pre_post_processors(config: DvrkGruConfig, dataset_stats: dict | None = None) -> Processors:
    return make_dvrk_pre_post_processors(config, dataset_stats)


def make_dvrk_lstm_pre_post_processors(
    config: DvrkLstmConfig, dataset_stats: dict | None = None
) -> Processors:
    return make_dvrk_pre_post_processors(config, dataset_stats)
