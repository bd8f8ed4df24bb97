"""lerobot-train for any LeRobot policy (ACT, Diffusion, ...) with this package's processor steps.

    python -m lerobot_dvrk.training.processor_train [--cameras p2_left,p1_left] [--resize 96,120] \
        [--extra-state observation.arm2.setpoint,...] [--relative-actions tool] -- <lerobot-train arguments>

The run is LeRobot's own lerobot-train; only the pipelines it builds for the policy get steps added
(the extra state first, the others just before the normaliser), which it saves with every checkpoint
(so lerobot-eval, lerobot-rollout and `lerobot-dvrk evaluate` run them as trained):

- `--cameras`: the policy's `--policy.input_features` are arm 2's pose and these cameras (LeRobot's own
  option, written here from the dataset's features; default: every feature of the dataset);
- `--resize H,W`: every camera frame resized (LeRobot's `ImageCropResizeProcessorStep`), for a
  one-frame policy without a size option of its own (ACT; Diffusion has `--policy.resize_shape`);
- `--extra-state`: these observation vectors concatenated into `observation.environment_state`, the
  one extra vector ACT and Diffusion read, normalised like the state
  (lerobot_policy_dvrk.processor_extra_state);
- `--relative-actions base|tool`: the policy learns each action as the motion from the measured pose
  at t, and its postprocessor turns it back into a pose command
  (lerobot_policy_dvrk.processor_relative_actions); the normaliser gets the motions' statistics over the
  training episodes.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from lerobot_dvrk.core.schema import CAMERAS, STATE, image_key

ENV_STATE = "observation.environment_state"


def _pair(text: str) -> tuple[int, int]:
    try:
        height, width = (int(v) for v in text.split(","))
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected H,W (e.g. 96,120), got {text!r}") from err
    if height <= 0 or width <= 0:
        raise argparse.ArgumentTypeError(f"expected positive H,W, got {text!r}")
    return height, width


def _names(text: str) -> list[str]:
    return [v for v in text.split(",") if v]


def _cameras(text: str) -> list[str]:
    cameras = _names(text)
    unknown = [c for c in cameras if c not in CAMERAS]
    if unknown or not cameras:
        raise argparse.ArgumentTypeError(f"unknown camera(s) {unknown}; expected some of {list(CAMERAS)}")
    return cameras


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cameras", type=_cameras, help="cameras the policy reads, e.g. p2_left,p1_left")
    parser.add_argument("--resize", type=_pair, help="H,W every frame is resized to before the policy")
    parser.add_argument(
        "--extra-state", type=_names, default=[], help="observation vectors for observation.environment_state"
    )
    parser.add_argument(
        "--relative-actions", choices=("base", "tool"), help="train on motions from the measured pose"
    )
    parser.add_argument("train_args", nargs=argparse.REMAINDER, help="-- then lerobot-train's arguments")


def option_value(arguments: list[str], option: str) -> str | None:
    """The last value given to a lerobot-train `option`, as `--option=value` or `--option value`."""
    values = [word.partition("=")[2] for word in arguments if word.startswith(f"{option}=")]
    values += [after for word, after in zip(arguments, arguments[1:], strict=False) if word == option]
    return values[-1] if values else None


def input_features(root: Path, cameras: list[str], resize, extra_state: list[str]) -> dict[str, Any]:
    """`--policy.input_features` of a policy reading arm 2's pose, `cameras` and the extra state."""
    features = json.loads((root / "meta" / "info.json").read_text())["features"]
    missing = [k for k in [STATE, *map(image_key, cameras), *extra_state] if k not in features]
    if missing:
        raise SystemExit(f"{root}: the dataset has no {missing}")
    out: dict[str, Any] = {STATE: {"type": "STATE", "shape": list(features[STATE]["shape"])}}
    for camera in cameras:
        height, width, channels = features[image_key(camera)]["shape"]
        height, width = resize or (height, width)
        out[image_key(camera)] = {"type": "VISUAL", "shape": [channels, height, width]}
    if extra_state:
        width = sum(int(features[k]["shape"][0]) for k in extra_state)
        out[ENV_STATE] = {"type": "ENV", "shape": [width]}
    return out


def lerobot_train_arguments(args: argparse.Namespace) -> list[str]:
    train_args = list(args.train_args)
    train_args = train_args[1:] if train_args[:1] == ["--"] else train_args
    if args.cameras or args.extra_state:
        if option_value(train_args, "--policy.input_features") is not None:
            raise SystemExit("give --cameras/--extra-state or --policy.input_features, not both")
        root = option_value(train_args, "--dataset.root")
        if root is None:
            raise SystemExit("--cameras and --extra-state read the dataset's features: give --dataset.root")
        cameras = args.cameras or []
        features = input_features(Path(root), cameras, args.resize, args.extra_state)
        train_args.append(f"--policy.input_features={json.dumps(features)}")
    return train_args


def relative_stats(cfg, dataset, frame: str) -> dict:
    """Statistics of the motions over the episodes lerobot-train trains on, for every chunk offset."""
    import numpy as np

    from lerobot_dvrk.core.schema import ACTION
    from lerobot_policy_dvrk.processor_relative_actions import relative_action_stats

    rows = dataset.hf_dataset.with_format("numpy")[:]
    episodes = np.asarray(rows["episode_index"]).reshape(-1)
    keep = (
        np.ones(len(episodes), bool)
        if cfg.dataset.episodes is None
        else np.isin(episodes, cfg.dataset.episodes)
    )
    offsets = list(cfg.policy.action_delta_indices or [0])
    quantiles = [k for k in dataset.meta.stats.get(ACTION, {}) if k.startswith("q") and k[1:].isdigit()]
    return relative_action_stats(
        np.asarray(rows[STATE])[keep],
        np.asarray(rows[ACTION])[keep],
        episodes[keep],
        offsets,
        frame,
        quantiles,
    )


def processors_wrapper(args: argparse.Namespace, found: dict):
    """lerobot-train's processors with the steps `args` ask for, before the normaliser."""

    def wrap(policy_cfg, preprocessor, postprocessor):
        from lerobot_dvrk.core.lerobot_compat.policies import (
            FeatureType,
            ImageCropResizeProcessorStep,
            NormalizerProcessorStep,
            RenameObservationsProcessorStep,
            hotswap_stats,
        )
        from lerobot_policy_dvrk.processor_extra_state import ExtraStateStep, extra_state_stats
        from lerobot_policy_dvrk.processor_relative_actions import (
            RelativePoseActionsStep,
            add_relative_actions,
            pair_relative_steps,
        )

        present = {type(s) for s in preprocessor.steps}
        added, first = [], []
        if args.extra_state and ExtraStateStep not in present:
            # First of all, where an observation's vectors are still as the robot or dataset gave them:
            # LeRobot's batch step then batches the new vector as it batches the state.
            first.append(ExtraStateStep(keys=list(args.extra_state)))
            normalizer = next(s for s in preprocessor.steps if isinstance(s, NormalizerProcessorStep))
            normalizer.norm_map = {
                **normalizer.norm_map,
                FeatureType.ENV: normalizer.norm_map[FeatureType.STATE],
            }
            stats = {
                **(normalizer.stats or {}),
                ENV_STATE: extra_state_stats(found["stats"], args.extra_state),
            }
            preprocessor = hotswap_stats(preprocessor, stats)
        if args.resize and ImageCropResizeProcessorStep not in present:
            if len(getattr(policy_cfg, "observation_delta_indices", None) or [0]) > 1:
                raise SystemExit(
                    f"--resize: {policy_cfg.type} reads a window of frames, which LeRobot's resize step does "
                    "not take; use the policy's own size option (Diffusion: --policy.resize_shape)"
                )
            added.append(ImageCropResizeProcessorStep(resize_size=tuple(args.resize)))
        steps = list(preprocessor.steps)
        at = next(i for i, s in enumerate(steps) if isinstance(s, NormalizerProcessorStep))
        renamed = next(
            (i + 1 for i, s in enumerate(steps) if isinstance(s, RenameObservationsProcessorStep)), 0
        )
        preprocessor.steps = steps[:renamed] + first + steps[renamed:at] + added + steps[at:]
        if args.relative_actions:
            if getattr(policy_cfg, "temporal_ensemble_coeff", None) is not None:
                raise SystemExit(
                    "relative actions and temporal ensembling: an ensemble averages actions predicted from "
                    "different poses, which as motions do not add up; train with n_action_steps instead"
                )
            if RelativePoseActionsStep in present:
                pair_relative_steps(preprocessor, postprocessor)
            else:
                preprocessor, postprocessor = add_relative_actions(
                    preprocessor,
                    postprocessor,
                    found["action_stats"],
                    args.relative_actions,
                    int(getattr(policy_cfg, "n_action_steps", 1) or 1),
                )
        return preprocessor, postprocessor

    return wrap


def run(args: argparse.Namespace) -> int:
    from lerobot_dvrk.core.lerobot_compat.runtime import run_lerobot_train

    train_args = lerobot_train_arguments(args)
    found: dict = {}

    def wrap_dataset(cfg, dataset):
        found.setdefault("stats", dataset.meta.stats)
        if args.relative_actions and "action_stats" not in found:
            found["action_stats"] = relative_stats(cfg, dataset, args.relative_actions)
        return dataset

    run_lerobot_train(train_args, wrap_dataset, processors_wrapper(args, found))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m lerobot_dvrk.training.processor_train", description=__doc__
    )
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
