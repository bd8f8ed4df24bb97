"""Every import of LeRobot internals goes through this module.

LeRobot moves things between releases; the rest of the package imports the names below from
here, so supporting LeRobot 0.5/0.6 means adding shims in this one file. Tested against 0.4.4.
"""

from __future__ import annotations

import numpy as np
from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import FeatureType, NormalizationMode, PolicyFeature
from lerobot.datasets import aggregate as aggregate_module  # conversion.video_concat swaps two of its names
from lerobot.datasets.aggregate import aggregate_datasets
from lerobot.datasets.compute_stats import compute_episode_stats, get_feature_stats
from lerobot.datasets.lerobot_dataset import CODEBASE_VERSION, LeRobotDataset, LeRobotDatasetMetadata
from lerobot.datasets.utils import (
    DEFAULT_FEATURES,
    INFO_PATH,
    create_lerobot_dataset_card,
    get_hf_features_from_features,
    load_info,
    write_info,
)
from lerobot.datasets.video_utils import _get_codec_options, resolve_vcodec
from lerobot.envs.configs import EnvConfig
from lerobot.optim.optimizers import AdamConfig
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.processor import (
    AddBatchDimensionProcessorStep,
    DeviceProcessorStep,
    NormalizerProcessorStep,
    PolicyAction,
    PolicyProcessorPipeline,
    RenameObservationsProcessorStep,
    UnnormalizerProcessorStep,
)
from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action
from lerobot.utils.constants import (
    ACTION,
    HF_LEROBOT_HOME,
    OBS_IMAGES,
    OBS_STATE,
    POLICY_POSTPROCESSOR_DEFAULT_NAME,
    POLICY_PREPROCESSOR_DEFAULT_NAME,
)

__all__ = [
    "ACTION",
    "CODEBASE_VERSION",
    "DEFAULT_FEATURES",
    "EnvConfig",
    "INFO_PATH",
    "OBS_IMAGES",
    "OBS_STATE",
    "FeatureType",
    "HF_LEROBOT_HOME",
    "LeRobotDataset",
    "LeRobotDatasetMetadata",
    "NormalizationMode",
    "PolicyFeature",
    "PreTrainedConfig",
    "aggregate_datasets",
    "aggregate_module",
    "codec_options",
    "compute_episode_stats",
    "create_lerobot_dataset_card",
    "get_feature_stats",
    "get_hf_features_from_features",
    "load_info",
    "resolve_vcodec",
    "write_info",
    # policy plugin (lerobot_policy_dvrk)
    "POLICY_POSTPROCESSOR_DEFAULT_NAME",
    "POLICY_PREPROCESSOR_DEFAULT_NAME",
    "AdamConfig",
    "AddBatchDimensionProcessorStep",
    "DeviceProcessorStep",
    "NormalizerProcessorStep",
    "PolicyAction",
    "PolicyProcessorPipeline",
    "PreTrainedPolicy",
    "RenameObservationsProcessorStep",
    "UnnormalizerProcessorStep",
    "policy_action_to_transition",
    "transition_to_policy_action",
]


def codec_options(vcodec: str, g: int | None = 2, crf: int | None = 30, preset: int | None = None) -> dict:
    """The encoder options LeRobot's own `encode_video_frames` uses, so our videos match its defaults."""
    return _get_codec_options(vcodec, g, crf, preset)


def image_stats_sample_indices(num_frames: int) -> list[int]:
    """The frames LeRobot samples for an episode's image stats (compute_stats.sample_indices)."""
    from lerobot.datasets.compute_stats import sample_indices

    return sample_indices(num_frames)


def downsample_for_stats(chw: np.ndarray) -> np.ndarray:
    """LeRobot's own image downsampling before stats (compute_stats.auto_downsample_height_width)."""
    from lerobot.datasets.compute_stats import auto_downsample_height_width

    return auto_downsample_height_width(chw)


def video_duration_s(path) -> float:
    from lerobot.datasets.video_utils import get_video_duration_in_s

    return get_video_duration_in_s(path)


def close_metadata_writer(meta: LeRobotDatasetMetadata) -> None:
    """Flush buffered episode rows to meta/episodes (0.4.4 keeps them until the writer closes)."""
    meta._close_writer()


# --- offline evaluation (lerobot_dvrk.evaluation) ---


def decode_episode_frames(dataset: LeRobotDataset, episode_index: int, video_key: str, timestamps: list):
    """(N, 3, H, W) float frames of one camera at episode-relative timestamps, via LeRobot's own reader.

    0.4.4 has no public batched per-episode decode; `_query_videos` is what `__getitem__` uses and
    applies the episode's offset inside the concatenated mp4.
    """
    frames = dataset._query_videos({video_key: list(timestamps)}, episode_index)[video_key]
    return frames.unsqueeze(0) if frames.dim() == 3 else frames  # LeRobot squeezes a single timestamp


def register_plugins() -> None:
    """Import the installed `lerobot_policy_*` (etc.) plugins, as lerobot-eval/-train do at start-up."""
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()


def load_pretrained_policy(pretrained_path, cli_overrides: list[str] | None = None):
    """Policy and its saved pre/post processors, loaded the way `lerobot-eval` loads them.

    `cli_overrides` are `--<field>=<value>` config overrides, as `lerobot-eval --policy.<field>=...`.
    """
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    register_plugins()
    config = PreTrainedConfig.from_pretrained(pretrained_path, cli_overrides=cli_overrides or [])
    config.pretrained_path = pretrained_path
    policy = get_policy_class(config.type).from_pretrained(pretrained_path, config=config)
    policy.to(config.device)
    policy.eval()
    preprocessor, postprocessor = make_pre_post_processors(
        policy_cfg=config,
        pretrained_path=str(pretrained_path),
        preprocessor_overrides={"device_processor": {"device": str(config.device)}},
    )
    return policy, preprocessor, postprocessor


def predict_action(observation: dict, policy, preprocessor, postprocessor, task: str, robot_type: str):
    """One deployment step exactly as `lerobot-record` takes it (lerobot.utils.control_utils)."""
    import torch
    from lerobot.utils.control_utils import predict_action as _predict_action

    device = torch.device(policy.config.device)
    return _predict_action(observation, policy, device, preprocessor, postprocessor, False, task, robot_type)
