"""`lerobot-dvrk evaluate`: score a trained policy offline on held-out trials, beside the baselines.

    lerobot-dvrk evaluate --policy.path <ckpt>/pretrained_model --dataset.root <dir> \
        --episodes 26-30 [--camera p2_left] [--out results/]

`write_outputs` writes `<out>/metrics.json` (for machines), `<out>/results.md` (a markdown table) and
`<out>/plots/*.png`; the command (lerobot_dvrk.cli.evaluate) also prints the table.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import torch

from lerobot_dvrk.core.lerobot_compat.policies import PreTrainedConfig
from lerobot_dvrk.core.lerobot_compat.runtime import load_pretrained_policy, register_plugins
from lerobot_dvrk.core.progress import progress
from lerobot_dvrk.core.schema import SETPOINT
from lerobot_dvrk.core.trials import format_trials
from lerobot_dvrk.evaluation.metrics import DEFAULT_THRESHOLD_DEG, DEFAULT_THRESHOLD_MM
from lerobot_dvrk.evaluation.plots import write_plots
from lerobot_dvrk.evaluation.replay_data import ReplayDataset
from lerobot_dvrk.evaluation.report import build_report, markdown_table
from lerobot_dvrk.evaluation.rollout import (
    EpisodePredictions,
    PolicyRunner,
    applicable_baselines,
    build_feed,
    camera_overrides,
    inference_image_keys,
    predict_episode,
    sees_setpoint,
)
from lerobot_policy_dvrk.processor_extra_state import ExtraStateStep
from lerobot_policy_dvrk.processor_relative_actions import bind_chunk_anchor


def evaluate_policy(
    policy_path: Path,
    data: ReplayDataset,
    trials: Sequence[int],
    cameras: Sequence[str | None],
    device: str | None = None,
    threshold_mm: float = DEFAULT_THRESHOLD_MM,
    threshold_deg: float = DEFAULT_THRESHOLD_DEG,
    config_overrides: Sequence[str] = (),
) -> tuple[dict, list[EpisodePredictions]]:
    """Roll the policy over every (camera, trial) and score it beside the baselines on the same steps.

    The policy is loaded afresh for each camera, with that camera as its inference view and
    `config_overrides` (`--<field>=<value>`, as `lerobot-eval --policy.<field>=<value>`). A chunking
    policy (ACT, Diffusion) is stepped as LeRobot steps it: `select_action` serves `n_action_steps`
    actions of each predicted chunk (or ACT's temporal ensemble), and a relative-action policy's
    postprocessor keeps the pose a chunk was predicted from until the chunk is served.
    """
    episodes: list[EpisodePredictions] = []
    vector_keys = [
        k for k, ft in data.meta.features.items() if ft["dtype"] == "float32" and k.startswith("observation.")
    ]
    with progress(desc="evaluate", total=len(cameras) * len(trials), unit="episode") as bar:
        for camera in cameras:
            config_class = PreTrainedConfig.get_choice_class(_policy_type(policy_path))
            overrides = camera_overrides(config_class, camera) + ([f"--device={device}"] if device else [])
            overrides += list(config_overrides)
            policy, preprocessor, postprocessor = load_pretrained_policy(policy_path, overrides)
            bind_chunk_anchor(policy, preprocessor)
            config = policy.config
            images = inference_image_keys(config)
            feed = build_feed(config, set(data.meta.features), vector_keys, camera)
            runner = PolicyRunner(policy, preprocessor, postprocessor, feed, images, data.meta.robot_type)
            for trial in trials:
                bar.set_postfix_str(f"trial {trial}, camera {camera or 'as trained'}")
                episodes.append(predict_episode(data.load(trial), runner.predict, runner.loss, camera))
                bar.update()
    setpoint = sees_setpoint(config) or reads_setpoint_as_extra_state(preprocessor)
    info = {
        "policy": {
            "path": str(policy_path),
            "type": config.type,
            "cameras_fed": [c or "as trained" for c in cameras],
            "loss": getattr(config, "loss", None),
            "sees_setpoint": setpoint,
            "device": str(config.device),
        },
        "dataset": {"root": str(data.root), "trials": list(trials), "trials_spec": format_trials(trials)},
    }
    report = build_report(episodes, applicable_baselines(setpoint), threshold_mm, threshold_deg, info)
    return report, episodes


def reads_setpoint_as_extra_state(preprocessor) -> bool:
    """Whether a policy's preprocessor hands it arm 2's setpoint inside its extra state vector (ACT,
    Diffusion: lerobot_policy_dvrk.processor_extra_state), which holds it to the setpoint baselines."""
    return any(isinstance(s, ExtraStateStep) and SETPOINT in s.keys for s in preprocessor.steps)


def _policy_type(policy_path: Path) -> str:
    """The `type` a saved policy config declares (plugins registered first, as lerobot-eval does)."""
    register_plugins()
    return json.loads((Path(policy_path) / "config.json").read_text())["type"]


def set_threads(threads: int | None) -> None:
    """Batch-1 stepping of a small CPU model gains nothing from intra-op threads on a busy machine
    (docs/performance.md)."""
    if threads is not None:
        torch.set_num_threads(threads)


def write_outputs(
    report: dict, episodes: Sequence[EpisodePredictions], out: Path, plots: bool = True
) -> None:
    out.mkdir(parents=True, exist_ok=True)
    if plots:
        report["plots"] = [str(p.relative_to(out)) for p in write_plots(episodes, out)]
    (out / "metrics.json").write_text(json.dumps(report, indent=2) + "\n")
    (out / "results.md").write_text(markdown_table(report))
