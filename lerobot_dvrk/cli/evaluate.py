"""`lerobot-dvrk evaluate`: score a trained policy offline on held-out trials (lerobot_dvrk.evaluation).

Prints the results table and writes `<out>/metrics.json`, `<out>/results.md` and `<out>/plots/`.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from lerobot_dvrk.cli.arguments import (
    add_threads_argument,
    check_device,
    lerobot_dataset,
    positive_float,
    pretrained_policy,
    trial_numbers,
)
from lerobot_dvrk.cli.errors import UsageError
from lerobot_dvrk.core.progress import summary
from lerobot_dvrk.core.schema import CAMERAS
from lerobot_dvrk.core.trials import format_trials


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--policy.path",
        dest="policy_path",
        type=pretrained_policy,
        required=True,
        help="a pretrained_model folder written by lerobot-train",
    )
    parser.add_argument(
        "--dataset.root",
        dest="dataset_root",
        type=lerobot_dataset,
        required=True,
        help="the converted LeRobot dataset",
    )
    parser.add_argument("--dataset.repo_id", dest="repo_id", default=None)
    parser.add_argument(
        "--episodes",
        type=trial_numbers,
        default=None,
        help="held-out trial numbers, e.g. 26-30 or 51,53 (default: the dataset's test split)",
    )
    parser.add_argument(
        "--camera",
        choices=CAMERAS,
        default=None,
        help="feed this camera to a one-image policy (default: the camera it was trained on)",
    )
    parser.add_argument(
        "--policy.n_action_steps",
        dest="n_action_steps",
        type=int,
        default=None,
        help="actions a chunking policy (ACT, Diffusion) serves of each chunk (default: as trained)",
    )
    parser.add_argument("--out", type=Path, default=Path("results"))
    parser.add_argument("--device", default=None, help="torch device (default: the policy's own)")
    parser.add_argument(
        "--threshold-mm",
        type=positive_float,
        help="position error that counts a step as a miss (default: 0.1)",
    )
    parser.add_argument(
        "--threshold-deg", type=positive_float, help="angle error that counts a step as a miss (default: 0.1)"
    )
    parser.add_argument("--no-plots", action="store_true")
    add_threads_argument(parser)


def run(args: argparse.Namespace) -> int:
    started = time.monotonic()
    if args.out.is_file():
        raise UsageError(f"--out {args.out} is a file: give a folder for the results")
    check_device(args.device)
    from lerobot_dvrk.evaluation.evaluate import evaluate_policy, set_threads, write_outputs
    from lerobot_dvrk.evaluation.metrics import DEFAULT_THRESHOLD_DEG, DEFAULT_THRESHOLD_MM
    from lerobot_dvrk.evaluation.replay_data import ReplayDataset
    from lerobot_dvrk.evaluation.report import markdown_table

    set_threads(args.threads)
    data = ReplayDataset(args.dataset_root, repo_id=args.repo_id)
    trials = args.episodes or data.test_trials()
    held = f"the dataset holds trials {format_trials(data.trials)}"
    if not trials:
        raise UsageError(f"{data.root} marks no trial as test split ({held}): choose them with --episodes")
    missing = sorted(set(trials) - set(data.trials))
    if missing:
        raise UsageError(f"--episodes {format_trials(missing)}: no such trial in {data.root} ({held})")
    threshold_mm = DEFAULT_THRESHOLD_MM if args.threshold_mm is None else args.threshold_mm
    threshold_deg = DEFAULT_THRESHOLD_DEG if args.threshold_deg is None else args.threshold_deg
    overrides = [] if args.n_action_steps is None else [f"--n_action_steps={args.n_action_steps}"]
    report, episodes = evaluate_policy(
        args.policy_path, data, trials, [args.camera], args.device, threshold_mm, threshold_deg, overrides
    )
    write_outputs(report, episodes, args.out, plots=not args.no_plots)
    print(markdown_table(report))
    print(summary(f"evaluated {len(trials)} trials", started, args.out))
    return 0
