"""What a LeRobot policy plugin is made of: configs, feature types, processor steps, constants.

The same names in every supported LeRobot release, but for the relative-action step pair, which LeRobot
has from 0.6 on (`RelativeActionsProcessorStep`, `AbsoluteActionsProcessorStep`: its loaders re-pair
them after loading a checkpoint, and 0.7's lerobot-eval and rollout hold the pair's anchor while a chunk
is served); before, both names are the plain `ProcessorStep`.
"""

from __future__ import annotations

from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import FeatureType, NormalizationMode, PipelineFeatureType, PolicyFeature
from lerobot.optim.optimizers import AdamConfig
from lerobot.optim.schedulers import CosineDecayWithWarmupSchedulerConfig
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.processor import (
    AddBatchDimensionProcessorStep,
    DeviceProcessorStep,
    NormalizerProcessorStep,
    ObservationProcessorStep,
    PolicyAction,
    PolicyProcessorPipeline,
    ProcessorStep,
    ProcessorStepRegistry,
    RenameObservationsProcessorStep,
    TransitionKey,
    UnnormalizerProcessorStep,
)
from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action
from lerobot.processor.hil_processor import ImageCropResizeProcessorStep
from lerobot.processor.normalize_processor import hotswap_stats
from lerobot.utils.constants import (
    ACTION,
    OBS_ENV_STATE,
    OBS_IMAGES,
    OBS_STATE,
    POLICY_POSTPROCESSOR_DEFAULT_NAME,
    POLICY_PREPROCESSOR_DEFAULT_NAME,
)

try:  # LeRobot >= 0.6
    from lerobot.processor.relative_action_processor import (
        AbsoluteActionsProcessorStep,
        RelativeActionsProcessorStep,
    )
except ImportError:  # 0.4.4
    AbsoluteActionsProcessorStep = RelativeActionsProcessorStep = ProcessorStep

__all__ = [
    "ACTION",
    "OBS_ENV_STATE",
    "OBS_IMAGES",
    "OBS_STATE",
    "POLICY_POSTPROCESSOR_DEFAULT_NAME",
    "POLICY_PREPROCESSOR_DEFAULT_NAME",
    "AbsoluteActionsProcessorStep",
    "AdamConfig",
    "AddBatchDimensionProcessorStep",
    "CosineDecayWithWarmupSchedulerConfig",
    "DeviceProcessorStep",
    "FeatureType",
    "ImageCropResizeProcessorStep",
    "NormalizationMode",
    "NormalizerProcessorStep",
    "ObservationProcessorStep",
    "PipelineFeatureType",
    "PolicyAction",
    "PolicyFeature",
    "PolicyProcessorPipeline",
    "PreTrainedConfig",
    "PreTrainedPolicy",
    "ProcessorStep",
    "ProcessorStepRegistry",
    "RelativeActionsProcessorStep",
    "RenameObservationsProcessorStep",
    "TransitionKey",
    "UnnormalizerProcessorStep",
    "hotswap_stats",
    "policy_action_to_transition",
    "transition_to_policy_action",
]
