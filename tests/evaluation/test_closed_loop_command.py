"""`lerobot-dvrk closed-loop --policy.path P --dataset.root D --episodes ...` on synthetic trials: every
trial in process, the policy beside the closed-loop baselines, metrics.json, results.md and plots."""

from __future__ import annotations

import json

import pytest

from lerobot_dvrk.cli import main
from lerobot_dvrk.evaluation.closed_loop_controllers import CLOSED_LOOP_BASELINES

TRIALS = [2, 3]


@pytest.fixture(scope="module")
def report(lstm_checkpoint, synthetic_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("closed_loop")
    args = ["closed-loop", "--policy.path", str(lstm_checkpoint), "--dataset.root", str(synthetic_dataset)]
    assert main([*args, "--episodes", "2,3", "--out", str(out), "--quiet"]) == 0
    return out, json.loads((out / "metrics.json").read_text())


def test_every_trial_runs_for_the_policy_and_each_baseline(report):
    out, metrics = report
    assert metrics["trials"] == TRIALS and metrics["path"] == "in_process"
    (policy,) = metrics["policies"]
    assert list(metrics["predictors"]) == [policy, *CLOSED_LOOP_BASELINES]
    for name, predictor in metrics["predictors"].items():
        assert [m["trial"] for m in predictor["per_trial"]] == TRIALS, name
        assert predictor["overall"]["n_trials"] == 2
    recorded = metrics["predictors"]["recorded"]["overall"]
    assert recorded["distance_max_mm"] < 1e-4 and recorded["progress"] == pytest.approx(1.0, abs=1e-6)
    hold = metrics["predictors"]["hold"]["overall"]
    assert hold["distance_mean_mm"] > recorded["distance_mean_mm"] + 0.1
    verdict = metrics["beats_hold"][policy]
    assert verdict["of"] == 2 and set(verdict["trials"]) <= set(TRIALS)


def test_results_md_and_plots_are_written(report):
    out, metrics = report
    table = (out / "results.md").read_text()
    assert "| predictor (all trials) |" in table and "| 3, hold |" in table
    assert "closer to the recorded path than hold" in table
    plots = sorted(metrics["plots"])
    assert plots == [
        "plots/closed_loop_overview.png",
        "plots/trial_02_closed_loop.png",
        "plots/trial_03_closed_loop.png",
    ]
    assert all((out / p).stat().st_size > 10_000 for p in plots)


def test_baselines_only_and_bad_input(synthetic_dataset, tmp_path, capsys):
    out = tmp_path / "b"
    args = ["closed-loop", "--dataset.root", str(synthetic_dataset), "--out", str(out), "--quiet"]
    assert main([*args, "--episodes", "4", "--baselines", "hold,recorded", "--no-plots"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert list(metrics["predictors"]) == ["hold", "recorded"] and "plots" not in metrics
    assert main([*args, "--episodes", "9"]) == 2
    assert "--episodes 9: no such trial" in capsys.readouterr().err
    assert main([*args, "--episodes", "4", "--baselines", "wait"]) == 2
