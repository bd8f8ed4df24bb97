"""`lerobot-dvrk reproduce` (tiny preset on the synthetic trials) and `evaluate` on its checkpoints, end
to end; and the experiment plans without training."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from lerobot_dvrk.core.schema import CAMERAS
from lerobot_dvrk.training.experiments import PRESETS, RECIPE_GROUPS, plan_runs
from lerobot_dvrk.training.jobs import training_job
from lerobot_dvrk.training.reproduce import select_runs

RUNS = ",".join(
    ["exp2_holdout_p1_left", "exp3_recipe_images_seed1000", "exp3_recipe_blind_seed1000"]
    + ["exp4_calibrated_holdout_p1_left"]
)


def test_plan_covers_the_four_experiments():
    runs = plan_runs(PRESETS["cpu"], [1, 2, 3, 4])
    paper = {e: [r for r in runs if r.experiment == e and r.group is None] for e in (1, 2, 3, 4)}
    assert [r.label for r in paper[1]] == ["custom CNN", "AlexNet", "VGG19", "MobileNet", "ResNet"]
    assert all(r.eval_cameras == ("p1_left", "p2_left", "p3_left") for r in paper[1])
    assert all(r.eval_cameras == CAMERAS for r in plan_runs(PRESETS["paper"], [1]))
    assert [dict(r.policy_args)["holdout_camera"] for r in paper[2]] == list(CAMERAS)
    assert [r.eval_cameras for r in paper[2]] == [(c,) for c in CAMERAS]
    assert [r.policy_type for r in paper[3]] == ["dvrk_cnn", "dvrk_rnn", "dvrk_gru", "dvrk_lstm"]
    assert all(r.encoder_from == "exp3_dvrk_cnn" for r in paper[3][1:])
    assert [r.eval_cameras for r in paper[4]] == [("p1_left",), ("p2_left",), ("p3_left",)]
    assert all(dict(r.policy_args)["use_calibration"] == "true" for r in paper[4])
    # the paper's rows keep the paper's inputs and constant learning rate, whatever the defaults are
    assert all(dict(r.policy_args)["use_setpoint"] == "false" for e in paper for r in paper[e])
    assert all(dict(r.policy_args)["use_lr_schedule"] == "false" for e in paper for r in paper[e])


def test_recipe_rows_come_with_and_without_images_for_every_seed():
    recipe = [r for r in plan_runs(PRESETS["cpu"], [3]) if r.group in RECIPE_GROUPS]
    assert [(r.group, r.seed) for r in recipe] == [
        (group, seed) for group in ("with images", "images constant") for seed in (1000, 1001, 1002)
    ]
    for run in recipe:
        args = dict(run.policy_args)
        assert run.policy_type == "dvrk_lstm" and "use_setpoint" not in args  # the policy's defaults
        assert args.get("use_images") == ("false" if run.group == "images constant" else None)
        assert run.image_size == 32
    job = training_job(
        recipe[0], PRESETS["cpu"], Path("d"), "local/x", [0], 10, Path("o"), None, None, Path("c")
    )
    arguments = dict(a.removeprefix("--").split("=", 1) for a in job.arguments)
    assert arguments["seed"] == "1000" and arguments["batch_size"] == "256" and arguments["steps"] == "1000"
    assert "policy.loss" not in arguments  # the preset's loss is for the paper's rows
    assert job.frame_cache == Path("c") / "32px" and job.command.startswith("OMP_NUM_THREADS=1 lerobot-dvrk")


def test_paper_preset_reuses_the_custom_cnn_as_the_feed_forward_row():
    runs = plan_runs(PRESETS["paper"], [1, 3])
    feed_forward = next(r for r in runs if r.name == "exp3_dvrk_cnn")
    assert feed_forward.reuse == "exp1_paper_cnn"
    selected = select_runs(runs, "exp3_dvrk_gru")
    assert [r.name for r in selected] == ["exp1_paper_cnn", "exp3_dvrk_cnn", "exp3_dvrk_gru"]
    with pytest.raises(ValueError, match="unknown run"):
        select_runs(runs, "exp9")


def test_training_job_trains_on_train_trials_only(tmp_path):
    run = plan_runs(PRESETS["paper"], [3])[1]  # dvrk_rnn
    job = training_job(
        run, PRESETS["paper"], tmp_path, "local/x", [0, 1, 2], 1200, tmp_path / "o", None, tmp_path / "c"
    )
    args = dict(a.removeprefix("--").split("=", 1) for a in job.arguments)
    assert args["dataset.episodes"] == "[0,1,2]"
    assert args["steps"] == str(40 * 1200 // 6)  # 40 epochs of 1200 frames, 6 items a batch
    assert args["policy.type"] == "dvrk_rnn" and args["policy.freeze_encoder"] == "true"
    assert args["policy.encoder_checkpoint"] == str(tmp_path / "c")
    assert job.command.startswith("lerobot-train --dataset.repo_id=local/x")
    cached = training_job(
        run, PRESETS["paper"], tmp_path, "local/x", [0], 10, tmp_path / "o", frame_caches=tmp_path
    )
    assert (
        cached.arguments
        == training_job(run, PRESETS["paper"], tmp_path, "local/x", [0], 10, tmp_path / "o").arguments
    )
    assert cached.command.startswith(
        f"lerobot-dvrk train --frame-cache {tmp_path / '224px'} -- --dataset.repo_id=local/x"
    )


@pytest.fixture(scope="module")
def tiny(synthetic_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    cmd = [sys.executable, "-m", "lerobot_dvrk.cli", "reproduce", "--dataset.root", str(synthetic_dataset)]
    cmd += ["--dataset.repo_id", "local/dvrk_synthetic", "--out", str(out), "--preset", "tiny"]
    cmd += ["--experiments", "2-4", "--runs", RUNS, "--results-md", str(out / "results.md")]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return out, done.stdout


@pytest.mark.slow
def test_reproduce_writes_results_with_split_baselines_and_paper_column(tiny):
    out, stdout = tiny
    results = json.loads((out / "results.json").read_text())
    assert results["split"]["train"] == [1, 2, 3] and results["split"]["test"] == [4]
    assert results["wall_minutes"] > 0
    assert "split: train trials 1-3; test trials 4" in stdout
    assert [r["name"] for r in results["runs"]] == RUNS.split(",")
    for row in results["runs"]:
        assert set(row["overall"]) == {"policy", "hold", "constant_velocity", "repeat_last_step"}
        assert row["overall"]["policy"]["n_steps"] == row["overall"]["hold"]["n_steps"] > 0
        assert row["overall"]["policy"]["loss"] is not None
        assert (out / "runs" / row["name"] / "eval" / "plots" / "error_histogram.png").is_file()
    page = (out / "results.md").read_text()
    for text in (
        "## Experiment 2",
        "## Experiment 3",
        "## Experiment 4",
        "[T4]",
        "baseline: hold",
        "test trials 4",
        "lerobot-dvrk train --frame-cache",  # the runs train from the frame cache
        "min (experiment 2: ",  # "..., which took N min (experiment 2: ...)"
    ):
        assert text in page
    root = json.loads((out / "results.json").read_text())["dataset"]["root"]
    assert str(out) not in page and root not in page and "--out <out>" in page  # no machine-local path


@pytest.mark.slow
def test_the_page_shows_the_papers_figures_and_what_vision_adds(tiny):
    out, _ = tiny
    page = (out / "results.md").read_text()
    held_out_camera_1 = next(line for line in page.splitlines() if line.startswith("| held-out p1_left |"))
    assert held_out_camera_1.endswith("| MaxPE 0.30, AvgPE 0.61, MaxOE 14.90, AvgOE 2.40, Loss 0.021 [T2] |")
    assert "[T2] Table 2 (custom CNN, test camera unseen in training)" in page
    assert (
        "## What vision adds" in page and "| with images | 1 |" in page and "| images constant | 1 |" in page
    )
    recipe = next(line for line in page.splitlines() if line.startswith("| recipe: LSTM + setpoint, with"))
    assert recipe.endswith("| - |")  # this package's own row: no paper figure


@pytest.mark.slow
def test_render_only_rewrites_the_page_from_the_results(tiny, tmp_path, monkeypatch):
    from lerobot_dvrk.cli import main
    from lerobot_dvrk.training import results_page
    from lerobot_dvrk.training.paper_figures import PaperRow

    out, _ = tiny
    figures = {(2, "Camera1"): PaperRow(2, "Camera1", {"AvgPE": "0.4321"})}
    monkeypatch.setattr(results_page, "paper_rows", lambda: figures)
    page = tmp_path / "results.md"
    before = (out / "results.json").read_bytes()
    assert main(["reproduce", "--out", str(out), "--render-only", "--results-md", str(page)]) == 0
    assert "AvgPE 0.4321 [T2]" in page.read_text() and "0.4321" not in (out / "results.md").read_text()
    assert (out / "results.json").read_bytes() == before  # nothing re-run, nothing rewritten


@pytest.mark.slow
def test_evaluate_cli_feeds_the_chosen_camera(tiny, tmp_path):
    from lerobot_dvrk.cli import main

    out, _ = tiny
    checkpoint = (
        out
        / "runs"
        / "exp4_calibrated_holdout_p1_left"
        / "train"
        / "checkpoints"
        / "last"
        / "pretrained_model"
    )
    results = tmp_path / "eval"
    root = json.loads((out / "results.json").read_text())["dataset"]["root"]
    args = ["evaluate", "--policy.path", str(checkpoint), "--dataset.root", root, "--episodes", "3-4"]
    assert main([*args, "--camera", "p2_left", "--out", str(results)]) == 0
    report = json.loads((results / "metrics.json").read_text())
    assert report["policy"]["cameras_fed"] == ["p2_left"]
    assert [(e["trial"], e["camera"]) for e in report["per_episode"]] == [(3, "p2_left"), (4, "p2_left")]
    assert report["baselines_compared"] == ["hold", "constant_velocity"]
    assert "verdict" in report and (results / "results.md").read_text().startswith("**Overall**")
    assert (results / "plots" / "trial_03_p2_left_trajectory.png").is_file()


def test_closed_loop_plan_has_the_recipe_both_ways_the_paper_lstm_and_reuses_experiment_3():
    from lerobot_dvrk.training.experiments import DRIFT_TRAINING, ONE_STEP_TRAINING, recipe_training

    alone = {r.name: r for r in plan_runs(PRESETS["cpu"], [6])}
    assert list(alone) == [
        "exp6_recipe_images",
        "exp6_recipe_blind",
        "exp6_drift_images",
        "exp6_drift_blind",
        "exp6_paper_cnn",
        "exp6_paper_lstm",
    ]
    for name, training in (("recipe", ONE_STEP_TRAINING), ("drift", DRIFT_TRAINING)):
        for variant in ("images", "blind"):
            run = alone[f"exp6_{name}_{variant}"]
            args = dict(run.policy_args)
            assert set(training) <= set(run.policy_args) and run.reuse is None
            assert args.get("use_images") == ("false" if variant == "blind" else None)
            assert run.image_size == 32 and run.eval_cameras == ("p1_left",)
    assert alone["exp6_paper_lstm"].encoder_from == "exp6_paper_cnn"
    assert dict(alone["exp6_paper_lstm"].policy_args)["use_setpoint"] == "false"  # the paper's inputs
    job = training_job(
        alone["exp6_drift_blind"], PRESETS["cpu"], Path("d"), "local/x", [0], 10, Path("o"), None, None
    )
    assert "--policy.drift_prob=0.5" in job.arguments and "--steps=1000" in job.arguments

    with_3 = {r.name: r for r in plan_runs(PRESETS["cpu"], [3, 6])}
    default = "drift" if recipe_training() == DRIFT_TRAINING else "recipe"
    other = {"drift": "recipe", "recipe": "drift"}[default]
    assert with_3[f"exp6_{default}_blind"].reuse == "exp3_recipe_blind_seed1000"
    assert with_3[f"exp6_{other}_blind"].reuse is None
    assert with_3["exp6_paper_lstm"].reuse == "exp3_dvrk_lstm" and "exp6_paper_cnn" not in with_3


@pytest.mark.slow
def test_reproduce_closed_loop_experiment_drives_the_sim_and_writes_its_table(synthetic_dataset, tmp_path):
    cmd = [sys.executable, "-m", "lerobot_dvrk.cli", "reproduce", "--dataset.root", str(synthetic_dataset)]
    cmd += ["--dataset.repo_id", "local/dvrk_synthetic", "--out", str(tmp_path), "--preset", "tiny"]
    cmd += ["--experiments", "6", "--runs", "exp6_recipe_blind,exp6_drift_blind"]
    cmd += ["--results-md", str(tmp_path / "results.md")]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    results = json.loads((tmp_path / "results.json").read_text())
    baselines = results["closed_loop_baselines"]
    assert set(baselines) == {"hold", "constant_velocity", "repeat_last_step", "recorded"}
    assert baselines["recorded"]["overall"]["distance_max_mm"] < 1e-3  # the floor: the recorded path back
    assert baselines["hold"]["overall"]["distance_mean_mm"] > 0
    for row in results["runs"]:
        loop = row["closed_loop"]
        assert [m["trial"] for m in loop["per_trial"]] == results["split"]["test"] == [4]
        assert loop["overall"]["n_steps"] == baselines["hold"]["overall"]["n_steps"] > 0
        assert isinstance(loop["beats_hold_every_trial"], bool) and "policy" in row["overall"]
    page = (tmp_path / "results.md").read_text()
    assert "## Experiment 6" in page and "### In closed loop" in page
    table = page[page.index("### In closed loop") :]
    for label in ("the recipe, trained one step at a time, images constant", "baseline: recorded"):
        assert f"| {label} |" in table
    assert "| trial 4 |" in table


def test_a_later_experiment_lands_beside_the_earlier_ones_of_the_same_folder(tmp_path):
    from lerobot_dvrk.training.reproduce import keep_other_experiments
    from lerobot_dvrk.training.results_page import render

    def results(command: str, experiments: list[int]) -> dict:
        return {
            "command": command,
            "date": "2026-12-15 12:38",
            "preset": {"name": "cpu", "description": "-"},
            "dataset": {"root": "/data/converted", "trials": [1, 2, 3, 4], "trials_spec": "1-4"},
            "split": {"train": [1, 2, 3], "test": [4], "rule": "-", "text": "train 1-3; test 4"},
            "thresholds": {"threshold_mm": 0.1, "threshold_deg": 1.0},
            "runs": [{"name": f"exp{e}", "experiment": e, "minutes": 1.0} for e in experiments],
            "wall_minutes": 1.0,
        }

    first = tmp_path / "results.json"
    first.write_text(json.dumps(results("reproduce --experiments 1-3", [1, 2, 3])))
    merged = keep_other_experiments(results("reproduce --experiments 3", [3]), first)
    assert [r["experiment"] for r in merged["runs"]] == [1, 2, 3]
    assert merged["earlier"] == [
        {"command": "reproduce --experiments 1-3", "date": "2026-12-15 12:38", "experiments": [1, 2]}
    ]
    first.write_text(json.dumps(merged))
    again = keep_other_experiments(results("reproduce --experiments 2", [2]), first)
    assert [e["experiments"] for e in again["earlier"]] == [[1], [3]]
    header = render({**again, "runs": []}).splitlines()
    assert "Experiment 1: from `reproduce --experiments 1-3` on 2026-12-15 12:38." in header
    other_split = results("reproduce --experiments 6", [6])
    other_split["split"] = {**other_split["split"], "test": [3, 4]}
    assert keep_other_experiments(other_split, first) == other_split  # another split: nothing is kept


def test_lerobot_policies_come_absolute_and_relative_with_and_without_a_camera():
    runs = [r for r in plan_runs(PRESETS["cpu"], [7]) if r.group == "lerobot"]
    assert sorted(r.name for r in runs) == sorted(
        f"exp7_{p}_{a}_{i}"
        for p in ("act", "diffusion")
        for a in ("absolute", "relative")
        for i in ("images", "blind")
    )
    for run in runs:
        options = " ".join(run.processor_options)
        assert ("--relative-actions tool" in options) == ("relative" in run.name)
        assert ("--cameras p1_left" in options) == ("images" in run.name)
        assert "--extra-state observation.arm2.setpoint,observation.arm1.pose" in options
        args = dict(run.policy_args)
        assert args["pretrained_backbone_weights"] == "null"  # nothing is downloaded
        # a windowed Diffusion resizes with its own option, ACT with the processor step
        assert ("--resize 48,60" in options) == (run.policy_type == "act" and "images" in run.name)
        assert (args.get("resize_shape") == "[48,60]") == (
            run.policy_type == "diffusion" and "images" in run.name
        )
        job = training_job(
            run, PRESETS["cpu"], Path("d"), "local/x", [0], 10, Path("o"), None, None, Path("c")
        )
        assert job.frame_cache is None and job.command.startswith(
            "python -m lerobot_dvrk.training.processor_train"
        )
        arguments = dict(a.removeprefix("--").split("=", 1) for a in job.arguments)
        budget = PRESETS["cpu"].lerobot_budget  # not the recipe's 1000 steps of batch 256
        assert (arguments["steps"], arguments["batch_size"]) == (str(budget.steps), str(budget.batch_size))
        assert arguments["seed"] == "1000"
        assert "policy.encoder" not in arguments and arguments["policy.type"] == run.policy_type
    recipe = {
        r.name: r for r in plan_runs(PRESETS["cpu"], [6, 7]) if r.experiment == 7 and r.group != "lerobot"
    }
    assert {name: r.reuse for name, r in recipe.items()} == {
        "exp7_recipe_images": "exp6_recipe_images",
        "exp7_recipe_blind": "exp6_recipe_blind",
    }


@pytest.mark.slow
def test_reproduce_lerobot_policies_experiment_scores_them_in_closed_loop_and_keeps_the_earlier_page(
    synthetic_dataset, tmp_path
):
    page = tmp_path / "results.md"
    earlier = [
        "# Results",
        "",
        "Generated by `lerobot-dvrk reproduce --experiments 5` on 2026-12-15 12:38, which took 3 min.",
        "",
        "**Preset `tiny`.** -",
        "",
        "**Dataset:** `<dataset>`, trials 1-4.",
        "",
        "**Split (by trial, never by frame):** {split}.",
        "",
        "## Summary",
        "",
        "Best policy by AvgPE: **exp5_recipe**.",
        "",
        "## Experiment 5: The recipe taken apart",
        "",
        "| the recipe, images constant | 0.0130 |",
    ]
    cmd = [sys.executable, "-m", "lerobot_dvrk.cli", "reproduce", "--dataset.root", str(synthetic_dataset)]
    cmd += ["--dataset.repo_id", "local/dvrk_synthetic", "--out", str(tmp_path), "--preset", "tiny"]
    cmd += ["--experiments", "7", "--runs", "exp7_act_relative_images,exp7_diffusion_absolute_blind"]
    cmd += ["--results-md", str(page)]
    from lerobot_dvrk.core.trials import split_trials

    page.write_text("\n".join(earlier).format(split=split_trials([1, 2, 3, 4]).describe()) + "\n")
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    results = json.loads((tmp_path / "results.json").read_text())
    rows = {row["name"]: row for row in results["runs"]}
    assert set(rows) == {"exp7_act_relative_images", "exp7_diffusion_absolute_blind"}
    for row in rows.values():
        assert row["closed_loop"]["overall"]["n_steps"] > 0 and row["train_minutes"] > 0
        assert row["eval_cameras"] == []  # scored on the cameras it was trained on
    assert rows["exp7_act_relative_images"]["policy_type"] == "act"
    text = page.read_text()
    assert "## Experiment 7" in text and "### In closed loop" in text and "Best on each metric" in text
    assert "| ACT, relative actions, camera p2_left |" in text  # the tiny preset's camera
    # the earlier page's experiment and summary stay, credited to the command that made them
    assert "| the recipe, images constant | 0.0130 |" in text and "**exp5_recipe**" in text
    assert "Experiment 5: from `lerobot-dvrk reproduce --experiments 5` on 2026-12-15 12:38." in text
    assert text.index("## Experiment 5") < text.index("## Experiment 7")


def test_an_earlier_page_is_kept_only_for_the_same_split_and_without_the_experiments_run_again(tmp_path):
    from lerobot_dvrk.training.carried_page import carry_page_sections, drop_rerun

    page = tmp_path / "results.md"
    page.write_text(
        "Generated by `reproduce --experiments 1-3` on 2026-12-15 12:38.\n"
        "Experiment 1: from `reproduce --experiments 1` on 2026-12-14 09:00.\n\n"
        "**Preset `cpu`.** -\n\n**Dataset:** `<dataset>`, trials 1-4.\n\n"
        "**Split (by trial, never by frame):** train 1-3; test 4.\n\n"
        "## Summary\n\nbest: exp2\n\n## Experiment 1: one\n\nrow 1\n\n## Experiment 2: two\n\nrow 2\n\n"
        "## Experiment 3: three\n\nrow 3\n\n## What vision adds\n\nvision\n"
    )
    results = {
        "preset": {"name": "cpu"},
        "dataset": {"trials_spec": "1-4"},
        "split": {"text": "train 1-3; test 4"},
        "runs": [{"experiment": 2}],
    }
    carried = carry_page_sections(results, page)
    sections = carried["carried_page"]["sections"]
    assert list(sections) == ["1", "3"] and sections["3"].endswith("## What vision adds\n\nvision")
    assert carried["carried_page"]["summary"] is None  # it named a run of experiment 2, run again
    assert carried["earlier"] == [
        {"command": "reproduce --experiments 1", "date": "2026-12-14 09:00", "experiments": [1]},
        {"command": "reproduce --experiments 1-3", "date": "2026-12-15 12:38", "experiments": [3]},
    ]
    assert drop_rerun(carried["carried_page"], {3})["sections"] == {"1": "## Experiment 1: one\n\nrow 1"}
    assert drop_rerun(carried["carried_page"], {1, 3}) is None
    other = {**results, "split": {"text": "train 1-2; test 3-4"}}
    assert carry_page_sections(other, page) == other
