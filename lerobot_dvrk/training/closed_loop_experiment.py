"""Experiment 6 of `lerobot-dvrk reproduce`: the trained policies driving the simulated dVRK over the
whole of every test trial, beside the closed-loop baselines.

Each row's policy runs once per test trial in the in-process closed loop (lerobot_dvrk.evaluation:
arm 2 stepped by the sim's follow model with the trial's recorded disturbance, every command through
the robot's guard, arm 1 and the cameras replayed); the baselines (hold, constant velocity, repeat last
step, and the recorded commands replayed open loop, the floor) run through the same loop once per
trial. A row beats hold where its mean distance from the recorded path is below hold's on every trial.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from lerobot_dvrk.core.progress import progress
from lerobot_dvrk.evaluation.closed_loop_controllers import (
    CLOSED_LOOP_BASELINES,
    PolicyController,
    baseline_controller,
)
from lerobot_dvrk.evaluation.closed_loop_metrics import overall_metrics
from lerobot_dvrk.evaluation.closed_loop_runner import run_closed_loop
from lerobot_dvrk.evaluation.replay_data import ReplayDataset

HOLD = "hold"
TARGET_MM = {"distance_mean_mm": 0.5, "distance_end_mm": 1.0}
"""What a policy should reach in closed loop on the test trials (averaged over trials), beside beating
hold on every trial."""


def closed_loop_figures(controller, data: ReplayDataset, trials: Sequence[int], what: str) -> dict:
    """{"overall": ..., "per_trial": [...]} of `controller` driving each of `trials`."""
    per_trial = []
    for trial in progress(trials, f"closed loop {what}", unit="trial"):
        per_trial.append(run_closed_loop(controller, data, trial).metrics)
    return {"overall": overall_metrics(per_trial), "per_trial": per_trial}


def closed_loop_baselines(data: ReplayDataset, trials: Sequence[int]) -> dict[str, dict]:
    """Each closed-loop baseline's figures on `trials`."""
    return {
        name: closed_loop_figures(baseline_controller(name), data, trials, name)
        for name in CLOSED_LOOP_BASELINES
    }


def closed_loop_row(
    name: str, checkpoint: Path, data: ReplayDataset, trials: Sequence[int], baselines: dict
) -> dict:
    """Run `name`'s policy on `trials` in closed loop: its figures and how they compare with hold's."""
    figures = closed_loop_figures(PolicyController.from_pretrained(checkpoint), data, trials, name)
    hold = {m["trial"]: m["distance_mean_mm"] for m in baselines[HOLD]["per_trial"]}
    figures["beats_hold_every_trial"] = all(
        m["distance_mean_mm"] < hold[m["trial"]] for m in figures["per_trial"]
    )
    overall = figures["overall"]
    figures["meets_target"] = figures["beats_hold_every_trial"] and all(
        overall[metric] <= bound for metric, bound in TARGET_MM.items()
    )
    return figures
