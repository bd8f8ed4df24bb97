"""`lerobot-dvrk reproduce`: re-run the paper's four experiments on a trial-level split.

    lerobot-dvrk reproduce --raw-dir <Data> --out results/ [--preset cpu|paper|tiny]
    lerobot-dvrk reproduce --dataset.root <converted> --out results/ --experiments 2,4

Trains every run with `lerobot-train` (from a frame cache: `lerobot-dvrk train`), evaluates it with
`lerobot-dvrk evaluate`'s rollout beside the baselines (and, for experiment 6, in closed loop on the
simulated dVRK beside the closed-loop baselines), and writes `<out>/results.json`,
`<out>/runs/<run>/eval/` (metrics, tables, plots) and the results page (default docs/results.md).
Finished checkpoints are reused on a re-run.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import shlex
import time
from dataclasses import replace
from pathlib import Path

from lerobot_dvrk.core.progress import progress, summary
from lerobot_dvrk.core.trials import format_trials, parse_trials, split_trials
from lerobot_dvrk.evaluation.evaluate import evaluate_policy, set_threads, write_outputs
from lerobot_dvrk.evaluation.metrics import DEFAULT_THRESHOLD_DEG, DEFAULT_THRESHOLD_MM
from lerobot_dvrk.evaluation.replay_data import ReplayDataset
from lerobot_dvrk.training.carried_page import carry_page_sections, drop_rerun
from lerobot_dvrk.training.closed_loop_experiment import closed_loop_baselines, closed_loop_row
from lerobot_dvrk.training.experiments import EXPERIMENTS, IN_CLOSED_LOOP, PRESETS, Preset, Run, plan_runs
from lerobot_dvrk.training.jobs import train, training_job
from lerobot_dvrk.training.results_page import render


def run(args: argparse.Namespace) -> int:
    if args.render_only:
        return _render_only(args.out / "results.json", args.results_md)
    started = time.monotonic()
    set_threads(args.threads)
    preset = PRESETS[args.preset]
    if args.device:
        preset = replace(preset, device=args.device)
    root = args.dataset_root or _convert(args.raw_dir, args.repo_id, args.out / "dataset", preset)
    data = ReplayDataset(root, repo_id=args.repo_id)
    split = split_trials(data.trials)
    print(f"split: {split.describe()}")
    runs = select_runs(plan_runs(preset, parse_trials(args.experiments)), args.runs)

    train_episodes = data.episode_indices(list(split.train))
    train_frames = sum(data.length(t) for t in split.train)
    frame_caches = None if args.no_frame_cache else args.frame_cache or args.out / "frame_cache"
    checkpoints: dict[str, Path] = {}
    commands: dict[str, str] = {}
    trainings: dict[str, str] = {}
    rows = []
    closed_baselines = None
    for r in (bar := progress(runs, "reproduce", unit="run")):
        bar.set_postfix_str(r.name)
        run_started = time.monotonic()
        train_minutes = None
        if r.reuse:
            checkpoints[r.name] = checkpoints[r.reuse]
            commands[r.name] = f"(the policy of {r.reuse})"
            trainings[r.name] = trainings[r.reuse]
        else:
            job = training_job(
                r,
                preset,
                Path(root),
                args.repo_id,
                train_episodes,
                train_frames,
                args.out / "runs" / r.name / "train",
                steps=args.steps,
                encoder_checkpoint=checkpoints[r.encoder_from] if r.encoder_from else None,
                frame_caches=frame_caches,
            )
            checkpoints[r.name] = train(job, retrain=args.retrain)
            train_minutes = round((time.monotonic() - run_started) / 60, 2)
            commands[r.name] = job.command
            trainings[r.name] = _training_summary(job.arguments)
        rows.append(_evaluate(r, checkpoints[r.name], data, list(split.test), preset, args.out))
        if r.experiment in IN_CLOSED_LOOP:
            closed_baselines = closed_baselines or closed_loop_baselines(data, list(split.test))
            rows[-1]["closed_loop"] = closed_loop_row(
                r.name, checkpoints[r.name], data, list(split.test), closed_baselines
            )
        rows[-1].update(
            command=commands[r.name],
            training=trainings[r.name],
            minutes=round((time.monotonic() - run_started) / 60, 2),
            train_minutes=train_minutes,
        )

    results = {
        "command": _command_line(args),
        "date": dt.datetime.now().strftime("%Y-%m-%d %H:%M"),
        "preset": {"name": preset.name, "description": preset.description},
        "dataset": {"root": str(root), "trials": data.trials, "trials_spec": format_trials(data.trials)},
        "split": {
            "train": list(split.train),
            "test": list(split.test),
            "rule": split.rule,
            "text": split.describe(),
        },
        "thresholds": {"threshold_mm": DEFAULT_THRESHOLD_MM, "threshold_deg": DEFAULT_THRESHOLD_DEG},
        "runs": rows,
        **({"closed_loop_baselines": closed_baselines} if closed_baselines else {}),
        "wall_minutes": round((time.monotonic() - started) / 60, 1),
    }
    results = keep_other_experiments(results, args.out / "results.json")
    results = carry_page_sections(results, args.results_md)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    _write_page(results, args.results_md, args.out)
    print(f"split: {split.describe()}")
    for row in rows:
        print(f"[{row['name']}] {row['verdict']['text']}")
    print(summary(f"reproduced {len(rows)} runs, results page {args.results_md}", started, args.out))
    return 0


def keep_other_experiments(results: dict, previous_json: Path) -> dict:
    """`results` plus the rows of every experiment it did not run from an earlier reproduction in the
    same folder (same dataset and split), so that one experiment re-run or added later lands on the page
    beside the others; the earlier runs' commands and dates are listed under `earlier`."""
    if not previous_json.is_file():
        return results
    previous = json.loads(previous_json.read_text())
    if previous["dataset"]["trials"] != results["dataset"]["trials"] or previous["split"] != results["split"]:
        return results
    ran = {row["experiment"] for row in results["runs"]}
    kept = [row for row in previous["runs"] if row["experiment"] not in ran]
    if not kept:
        return results
    kept_experiments = {row["experiment"] for row in kept}
    earlier = [
        {**e, "experiments": [x for x in e["experiments"] if x in kept_experiments]}
        for e in previous.get("earlier", [])
        if set(e["experiments"]) & kept_experiments
    ]
    earlier = [
        *earlier,
        {
            "command": previous["command"],
            "date": previous["date"],
            "experiments": sorted(kept_experiments - {x for e in earlier for x in e["experiments"]}),
        },
    ]
    merged = {**results, "runs": sorted([*kept, *results["runs"]], key=lambda row: row["experiment"])}
    merged["earlier"] = earlier
    if "closed_loop_baselines" in previous and "closed_loop_baselines" not in results:
        merged["closed_loop_baselines"] = previous["closed_loop_baselines"]
    carried = previous.get("carried_page") and drop_rerun(previous["carried_page"], ran)
    if carried:
        merged["carried_page"] = carried
    return merged


def _render_only(results_json: Path, results_md: Path) -> int:
    """Re-render a finished reproduction: its figures as recorded, the paper's figures and the preset's
    description as the code has them now (each table's training column shows what every run did)."""
    if not results_json.is_file():
        raise FileNotFoundError(f"{results_json}: no results to render; run reproduce without --render-only")
    results = json.loads(results_json.read_text())
    name = results["preset"]["name"]
    if name in PRESETS:
        results["preset"]["description"] = PRESETS[name].description
    _write_page(results, results_md, results_json.parent)
    print(f"wrote {results_md} from {results_json}")
    return 0


def _write_page(results: dict, results_md: Path, out: Path) -> None:
    results_md.parent.mkdir(parents=True, exist_ok=True)
    results_md.write_text(render(results, out))


def select_runs(runs: list[Run], names: str | None) -> list[Run]:
    """The runs named (all if None), plus every run they reuse or take an encoder from, in plan order."""
    if names is None:
        return runs
    by_name = {r.name: r for r in runs}
    wanted = {n.strip() for n in names.split(",") if n.strip()}
    unknown = sorted(wanted - set(by_name))
    if unknown:
        raise ValueError(f"unknown run(s) {unknown}; the chosen experiments have {sorted(by_name)}")
    pending = list(wanted)
    while pending:
        r = by_name[pending.pop()]
        for dep in (r.reuse, r.encoder_from):
            if dep and dep not in wanted:
                wanted.add(dep)
                pending.append(dep)
    return [r for r in runs if r.name in wanted]


def _evaluate(
    r: Run, checkpoint: Path, data: ReplayDataset, test: list[int], preset: Preset, out: Path
) -> dict:
    cameras = list(r.eval_cameras) or [None]  # None: the cameras it was trained on (ACT, Diffusion)
    report, episodes = evaluate_policy(checkpoint, data, test, cameras, preset.device)
    # Plots for the first evaluated camera only: the others add pictures, not information.
    write_outputs(report, [e for e in episodes if e.camera == cameras[0]], out / "runs" / r.name / "eval")
    return {
        "name": r.name,
        "experiment": r.experiment,
        "experiment_title": EXPERIMENTS[r.experiment],
        "label": r.label,
        "policy_type": r.policy_type,
        "encoder": r.encoder,
        "eval_cameras": list(r.eval_cameras),
        "group": r.group,
        "seed": r.seed,
        "checkpoint": str(checkpoint),
        "overall": report["overall"],
        "baselines_compared": report["baselines_compared"],
        "verdict": report["verdict"],
    }


def _training_summary(arguments: tuple[str, ...]) -> str:
    keep = (
        "--steps=",
        "--batch_size=",
        "--policy.image_size=",
        "--policy.camera_mode=",
        "--policy.loss=",
        "--seed=",
    )
    return ", ".join(a.removeprefix("--") for a in arguments if a.startswith(keep))


def _convert(raw_dir: Path, repo_id: str, root: Path, preset: Preset) -> Path:
    if (root / "meta" / "info.json").is_file():
        print(f"reusing the converted dataset at {root}")
        return root
    from lerobot_dvrk_conversion.convert import convert_release

    print(f"converting {raw_dir} into {root} ({preset.vcodec})")
    convert_release(raw_dir, repo_id=repo_id, root=root, vcodec=preset.vcodec)
    return root


def _command_line(args: argparse.Namespace) -> str:
    """The reproduce command that regenerates these results."""
    words = ["lerobot-dvrk", "reproduce"]
    words += ["--raw-dir", str(args.raw_dir)] if args.raw_dir else ["--dataset.root", str(args.dataset_root)]
    words += ["--out", str(args.out), "--preset", args.preset, "--experiments", args.experiments]
    for flag, value in (("--runs", args.runs), ("--steps", args.steps), ("--device", args.device)):
        if value is not None:
            words += [flag, str(value)]
    if args.no_frame_cache:
        words.append("--no-frame-cache")
    return shlex.join(words)
