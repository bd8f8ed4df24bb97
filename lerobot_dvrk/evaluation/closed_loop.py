"""How far a policy driving the simulated dVRK drifts from the trial the sim replays, beside its offline
one-step figures on the same trial.

Closed loop (a `lerobot-rollout` recording against `lerobot-dvrk sim`, imported with the release's
features): the sim shows sample i of the trial at the robot's tick i, so episode frame i is trial sample
i; the policy's command there is compared with the trial's recorded command (AvgPE / MaxPE, mm), and
the arm's measured position with the recorded one. Arm 2 follows the policy, so errors compound: this
is the drift. Offline (`evaluate`): every step starts from the recorded observation, so nothing
compounds; the one-step error is the policy's floor.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lerobot_dvrk.core.geometry import MM_PER_M
from lerobot_dvrk.core.lerobot_compat.datasets import LeRobotDataset
from lerobot_dvrk.core.schema import ACTION, STATE
from lerobot_dvrk.evaluation.metrics import step_errors, summarize
from lerobot_dvrk.evaluation.predictions import POLICY
from lerobot_dvrk.evaluation.replay_data import ReplayDataset

REPORTED = ("n_steps", "AvgPE_mm", "MaxPE_mm", "AvgOE_deg", "MaxOE_deg")


def episode_vectors(root: Path, keys: tuple[str, ...] = (STATE, ACTION)) -> list[dict[str, np.ndarray]]:
    """Per episode of the dataset at `root`, the (T, 7) vectors of `keys`."""
    dataset = LeRobotDataset(f"local/{Path(root).name}", root=root)
    rows = dataset.hf_dataset.with_format("numpy")[:]
    out = []
    for e in range(dataset.meta.total_episodes):
        row = dataset.meta.episodes[e]
        start, stop = int(row["dataset_from_index"]), int(row["dataset_to_index"])
        out.append({k: np.asarray(rows[k][start:stop], dtype=np.float64) for k in keys})
    return out


def closed_loop_drift(rollout: Path, trial_states: np.ndarray, trial_commands: np.ndarray) -> list[dict]:
    """Per rollout episode: its commands against the trial's at the same samples, and how far the arm
    ended up from where it was recorded."""
    results = []
    for index, episode in enumerate(episode_vectors(rollout)):
        n = min(len(episode[ACTION]), len(trial_commands))
        metrics = summarize(step_errors(episode[ACTION][:n], trial_commands[:n]))
        arm = np.linalg.norm(episode[STATE][:n, :3] - trial_states[:n, :3], axis=1) * MM_PER_M
        results.append(
            {
                "episode": index,
                **{k: metrics[k] for k in REPORTED},
                "arm_drift_mean_mm": float(arm.mean()),
                "arm_drift_max_mm": float(arm.max()),
                "arm_drift_end_mm": float(arm[-1]),
            }
        )
    return results


def closed_loop_report(rollout: Path, dataset_root: Path, trial: int, policy_path: Path | None) -> dict:
    """The closed-loop drift of every rollout episode and, with `policy_path`, the policy's offline
    one-step figures (and the baselines') on the same trial."""
    data = ReplayDataset(dataset_root)
    replay = data.load(trial)
    report: dict = {
        "trial": trial,
        "trial_steps": len(replay),
        "closed_loop": closed_loop_drift(rollout, replay.states, replay.commands),
    }
    if policy_path is not None:
        from lerobot_dvrk.evaluation.evaluate import evaluate_policy

        offline, _ = evaluate_policy(Path(policy_path), data, [trial], [None])
        report["offline"] = {
            name: {k: metrics[k] for k in REPORTED} for name, metrics in offline["overall"].items()
        }
    return report


def markdown(report: dict) -> str:
    """The report as a table: closed-loop episodes, then the offline one-step rows."""
    lines = [
        f"Trial {report['trial']} ({report['trial_steps']} steps); PE in mm, OE in degrees.",
        "",
        "| run | steps | AvgPE | MaxPE | AvgOE | MaxOE | arm drift mean / max / end |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in report["closed_loop"]:
        drift = " / ".join(f"{row[f'arm_drift_{k}_mm']:.3f}" for k in ("mean", "max", "end"))
        lines.append(
            f"| closed loop, episode {row['episode']} | {row['n_steps']} | {row['AvgPE_mm']:.4f} | "
            f"{row['MaxPE_mm']:.4f} | {row['AvgOE_deg']:.4f} | {row['MaxOE_deg']:.4f} | {drift} |"
        )
    for name, row in report.get("offline", {}).items():
        label = "offline one-step, policy" if name == POLICY else f"offline one-step, {name}"
        lines.append(
            f"| {label} | {row['n_steps']} | {row['AvgPE_mm']:.4f} | {row['MaxPE_mm']:.4f} | "
            f"{row['AvgOE_deg']:.4f} | {row['MaxOE_deg']:.4f} | - |"
        )
    return "\n".join(lines) + "\n"
