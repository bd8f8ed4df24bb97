"""Running LeRobot: plugin discovery, policy factories, one deployment step, hooks into lerobot-train.

LeRobot 0.6 moved the control utilities to `lerobot.common` and builds lerobot-train's datasets with
`make_train_eval_datasets` (0.4.4: `make_dataset`); each release adds fields to a saved policy config
(`CONFIG_FIELDS_ADDED`); the rest is the same in every supported release. The arguments that keep
lerobot-train off its experiment tracker are in `lerobot_compat.tracking` (known without LeRobot).
"""

from __future__ import annotations

import dataclasses
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import draccus
import torch
from draccus.utils import DecodingError
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.policies.factory import (
    get_policy_class,
    make_policy,
    make_policy_config,
    make_pre_post_processors,
)
from lerobot.utils.import_utils import register_third_party_plugins
from packaging.version import Version

from lerobot_dvrk.core.lerobot_compat import LEROBOT_VERSION
from lerobot_dvrk.core.lerobot_compat.policies import PreTrainedConfig

try:  # LeRobot >= 0.6
    from lerobot.common.control_utils import predict_action as _predict_action
except ImportError:  # 0.4.4
    from lerobot.utils.control_utils import predict_action as _predict_action

__all__ = [
    "CONFIG_FIELDS_ADDED",
    "LEROBOT_TRAIN_MODULE",
    "CheckpointVersionError",
    "get_policy_class",
    "load_pretrained_config",
    "load_pretrained_policy",
    "make_policy",
    "make_policy_config",
    "make_pre_post_processors",
    "parse_train_config",
    "predict_action",
    "register_plugins",
    "resolve_delta_timestamps",
    "run_lerobot_train",
]

LEROBOT_TRAIN_MODULE = "lerobot.scripts.lerobot_train"
"""`python -m` target of lerobot-train (its console script's module in every supported release)."""

DatasetWrapper = Callable[[Any, Any], Any]
"""(lerobot-train's config, a dataset it built) -> the dataset to train on instead."""
ProcessorsWrapper = Callable[[Any, Any, Any], tuple[Any, Any]]
"""(the policy config, the preprocessor, the postprocessor lerobot-train made) -> the pair to train with."""


def register_plugins() -> None:
    """Import the installed `lerobot_policy_*` (etc.) plugins, as lerobot-eval/-train do at start-up."""
    register_third_party_plugins()


CONFIG_FIELDS_ADDED = {"pretrained_revision": "0.6", "dtype": "0.7"}
"""Fields that a LeRobot release of the supported range added to every policy config.json, and which
release (0.6: the Hub revision it was loaded from; 0.7: the parameters' storage dtype). LeRobot's config
decoder refuses unknown fields, so a checkpoint saved by that release does not load in an earlier one;
a checkpoint saved by an earlier release loads in every later one (its processors' files are the same
in every release of the range)."""


class CheckpointVersionError(ValueError):
    """A checkpoint's config.json has fields the installed LeRobot (or policy plugin) does not know."""


def load_pretrained_config(pretrained_path: Path | str, cli_overrides: list[str] | None = None):
    """The policy config saved at `pretrained_path`, as `lerobot-eval --policy.path` reads it.

    A config.json with fields the installed releases do not know (a checkpoint saved by a later
    LeRobot) raises CheckpointVersionError naming them and the release that added them.
    """
    register_plugins()
    try:
        return PreTrainedConfig.from_pretrained(pretrained_path, cli_overrides=cli_overrides or [])
    except DecodingError as error:
        unknown = _unknown_config_fields(Path(pretrained_path))
        if not unknown:
            raise
        added = {n: CONFIG_FIELDS_ADDED[n] for n in unknown if n in CONFIG_FIELDS_ADDED}
        if added:
            release = max(added.values(), key=Version)
            fields = ", ".join(f"{n} (added in LeRobot {added[n]})" if n in added else n for n in unknown)
            message = (
                f"saved with LeRobot >= {release}, it does not load in the installed LeRobot "
                f"{LEROBOT_VERSION}: its config.json has {fields}. Load it with LeRobot >= {release}; "
                f"checkpoints saved with LeRobot {LEROBOT_VERSION} load in it and in every later "
                "supported release."
            )
        else:
            message = (
                f"its config.json has {', '.join(unknown)}, unknown to the installed LeRobot "
                f"{LEROBOT_VERSION} and lerobot_policy_dvrk: it was saved by later releases of them."
            )
        raise CheckpointVersionError(f"{pretrained_path}: {message}") from error


def _unknown_config_fields(folder: Path) -> list[str]:
    """Fields of a local checkpoint's config.json that its policy type's config class lacks."""
    try:
        saved = json.loads((folder / "config.json").read_text())
        config_class = PreTrainedConfig.get_choice_class(saved["type"])
    except (OSError, ValueError, KeyError):
        return []
    known = {field.name for field in dataclasses.fields(config_class)}
    return sorted(set(saved) - known - {"type"})


def load_pretrained_policy(pretrained_path: Path | str, cli_overrides: list[str] | None = None):
    """Policy and its saved pre/post processors, loaded the way `lerobot-eval` loads them.

    `cli_overrides` are `--<field>=<value>` config overrides, as `lerobot-eval --policy.<field>=...`.
    A checkpoint of a later LeRobot raises CheckpointVersionError (see `load_pretrained_config`).
    """
    config = load_pretrained_config(pretrained_path, cli_overrides)
    config.pretrained_path = pretrained_path
    policy = get_policy_class(config.type).from_pretrained(pretrained_path, config=config)
    policy.to(config.device)
    policy.eval()
    preprocessor, postprocessor = make_pre_post_processors(
        policy_cfg=config,
        pretrained_path=str(pretrained_path),
        preprocessor_overrides={"device_processor": {"device": str(config.device)}},
    )
    _pair_relative_steps(preprocessor, postprocessor)
    return policy, preprocessor, postprocessor


def _pair_relative_steps(preprocessor, postprocessor) -> None:
    """Link a loaded postprocessor's relative-to-absolute action step to the preprocessor's step that
    caches the anchor pose, a link no saved pipeline keeps (LeRobot >= 0.6 makes it for its own pair
    and subclasses of it; 0.4.4 has no such pair)."""
    anchor = next((s for s in preprocessor.steps if hasattr(s, "bind_action_queue")), None)
    for step in postprocessor.steps:
        if anchor is not None and getattr(step, "relative_step", False) is None:
            step.relative_step = anchor


def predict_action(observation: dict, policy, preprocessor, postprocessor, task: str, robot_type: str):
    """One deployment step exactly as `lerobot-record` takes it."""
    device = torch.device(policy.config.device)
    return _predict_action(observation, policy, device, preprocessor, postprocessor, False, task, robot_type)


def parse_train_config(train_args: list[str]):
    """lerobot-train's config as its parser reads `train_args` (plugins registered first), before
    lerobot-train validates it (resolving presets and paths, creating nothing). Raises SystemExit, as
    lerobot-train exits, on an argument it does not know."""
    from lerobot.configs.train import TrainPipelineConfig

    register_plugins()
    return draccus.parse(TrainPipelineConfig, args=train_args)


def run_lerobot_train(
    train_args: list[str],
    wrap_dataset: DatasetWrapper | None = None,
    wrap_processors: ProcessorsWrapper | None = None,
) -> None:
    """Run lerobot-train's `main` on `train_args`, every dataset it builds passed through `wrap_dataset`,
    the policy's processors through `wrap_processors`.

    lerobot-train's dataset and processor factories are its hooks (it saves the processors it trained
    with in every checkpoint); each process of a multi-process (`accelerate launch`) run builds and
    wraps its own.
    """
    from lerobot.scripts import lerobot_train

    if wrap_processors is not None:
        make_both_processors = lerobot_train.make_pre_post_processors

        def make_pre_post_processors(policy_cfg, *args, **kwargs):
            preprocessor, postprocessor = make_both_processors(policy_cfg, *args, **kwargs)
            return wrap_processors(policy_cfg, preprocessor, postprocessor)

        lerobot_train.make_pre_post_processors = make_pre_post_processors

    if wrap_dataset is not None:
        if hasattr(lerobot_train, "make_train_eval_datasets"):  # LeRobot >= 0.6: (train, eval or None)
            make_both = lerobot_train.make_train_eval_datasets

            def make_train_eval_datasets(cfg):
                train, held_out = make_both(cfg)
                return wrap_dataset(cfg, train), None if held_out is None else wrap_dataset(cfg, held_out)

            lerobot_train.make_train_eval_datasets = make_train_eval_datasets
        else:  # 0.4.4
            make_one = lerobot_train.make_dataset
            lerobot_train.make_dataset = lambda cfg: wrap_dataset(cfg, make_one(cfg))
    sys.argv = ["lerobot-train", *train_args]
    lerobot_train.main()
