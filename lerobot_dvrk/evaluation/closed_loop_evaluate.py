"""Every policy and closed-loop baseline over every listed trial, in process, and the outputs of
`lerobot-dvrk closed-loop`: metrics.json, results.md and plots/."""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from lerobot_dvrk.core.progress import progress
from lerobot_dvrk.evaluation.closed_loop_controllers import (
    CLOSED_LOOP_BASELINES,
    Controller,
    PolicyController,
    baseline_controller,
)
from lerobot_dvrk.evaluation.closed_loop_plots import write_plots
from lerobot_dvrk.evaluation.closed_loop_report import markdown
from lerobot_dvrk.evaluation.closed_loop_runner import ClosedLoopResult, run_closed_loop
from lerobot_dvrk.evaluation.replay_data import ReplayDataset

PolicyRun = Callable[[str, Path, Sequence[int]], list[ClosedLoopResult]]
"""How a policy is run on the trials: in process (the default) or through the ROS sim."""


def policy_label(path: Path, taken: Sequence[str]) -> str:
    """A short unique name for a policy: the run folder above `checkpoints/`, else the folder's name."""
    parts = Path(path).resolve().parts
    label = parts[parts.index("checkpoints") - 1] if "checkpoints" in parts[1:] else Path(path).name
    name, n = label, 2
    while name in taken:
        name, n = f"{label}_{n}", n + 1
    return name


def run_trials(
    controller: Controller, data: ReplayDataset, trials: Sequence[int], bar
) -> list[ClosedLoopResult]:
    results = []
    for trial in trials:
        bar.set_postfix_str(f"trial {trial}")
        results.append(run_closed_loop(controller, data, trial))
        bar.update()
    return results


def evaluate_closed_loop(
    policies: Mapping[str, Path],
    data: ReplayDataset,
    trials: Sequence[int],
    baselines: Sequence[str] = CLOSED_LOOP_BASELINES,
    policy_run: PolicyRun | None = None,
) -> dict[str, list[ClosedLoopResult]]:
    """Predictor name -> its closed-loop result on each trial: the policies (in process unless
    `policy_run` says otherwise), then the baselines, in process."""
    results: dict[str, list[ClosedLoopResult]] = {}
    in_process = policy_run is None
    total = len(trials) * (len(baselines) + (len(policies) if in_process else 0))
    for name, path in policies.items():
        if not in_process:
            results[name] = policy_run(name, path, trials)
    with progress(desc="closed loop", total=total, unit="trial") as bar:
        if in_process:
            for name, path in policies.items():
                results[name] = run_trials(PolicyController.from_pretrained(path), data, trials, bar)
        for name in baselines:
            results[name] = run_trials(baseline_controller(name), data, trials, bar)
    return results


def write_outputs(
    report: dict, results: Mapping[str, Sequence[ClosedLoopResult]], out: Path, plots: bool = True
) -> None:
    out.mkdir(parents=True, exist_ok=True)
    if plots:
        report["plots"] = [str(p.relative_to(out)) for p in write_plots(results, report["policies"], out)]
    (out / "metrics.json").write_text(json.dumps(report, indent=2) + "\n")
    (out / "results.md").write_text(markdown(report))
