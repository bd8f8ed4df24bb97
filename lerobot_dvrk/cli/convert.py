"""`lerobot-dvrk convert`: raw release -> LeRobot v3.0 dataset (lerobot_dvrk_conversion.convert).

Before any trial is converted it checks what is cheap to check: the raw folder and its trial folders,
the output path and the video codec.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

from lerobot_dvrk.cli.arguments import existing_dir, existing_file, output_root, positive_int, trial_numbers
from lerobot_dvrk.cli.errors import UsageError
from lerobot_dvrk.core.progress import summary
from lerobot_dvrk.core.trials import format_trials
from lerobot_dvrk_conversion.raw_layout import list_trials

CODECS = "libsvtav1 or h264"


def start_offset(text: str) -> tuple[int, float]:
    trial, _, seconds = text.partition("=")
    try:
        return int(trial), float(seconds)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected TRIAL=SECONDS, got {text!r}") from err


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--raw-dir", type=existing_dir, required=True, help="the release's Data/ folder")
    parser.add_argument("--repo-id", required=True, help="e.g. <org>/dvrk_needle_insertion")
    parser.add_argument("--root", type=Path, help="output folder (default: $HF_LEROBOT_HOME/<repo-id>)")
    parser.add_argument("--trials", type=trial_numbers, help="e.g. 1-50 or 1-10,12 (default: all folders)")
    parser.add_argument("--workers", type=positive_int, help="parallel trials (default: all cores)")
    parser.add_argument("--vcodec", default="libsvtav1", help=f"{CODECS} (libsvtav1 is LeRobot's default)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing dataset at --root")
    parser.add_argument("--skip-bad", action="store_true", help="convert the good trials, list the bad ones")
    parser.add_argument("--resume", action="store_true", help="reuse trials finished by an interrupted run")
    parser.add_argument(
        "--start-offset",
        type=start_offset,
        action="append",
        default=[],
        metavar="TRIAL=SECONDS",
        help="video start offset for a trial missing from (or overriding) the authors' table",
    )
    parser.add_argument(
        "--offsets-file", type=existing_file, help="CSV trial,seconds replacing the authors' table"
    )
    parser.add_argument("--push-to-hub", action="store_true", help="push the result to the Hub afterwards")


def run(args: argparse.Namespace) -> int:
    started = time.monotonic()
    _check_trials(args.raw_dir, args.trials)
    root = output_root(args.root, args.repo_id, args.overwrite)
    from lerobot_dvrk.core.lerobot_compat.formats import encoder_options
    from lerobot_dvrk_conversion.convert import convert_release

    try:
        encoder_options(args.vcodec)
    except ValueError as err:
        raise UsageError(f"unknown --vcodec {args.vcodec!r}: use {CODECS}") from err

    logging.basicConfig(level=logging.WARNING)
    report = convert_release(
        args.raw_dir,
        args.repo_id,
        root,
        trials=args.trials,
        workers=args.workers,
        vcodec=args.vcodec,
        overwrite=args.overwrite,
        skip_bad=args.skip_bad,
        resume=args.resume,
        start_offsets=dict(args.start_offset),
        offsets_file=args.offsets_file,
    )
    for trial, reason in report.skipped.items():
        print(f"lerobot-dvrk convert: skipped trial {trial}: {reason}", file=sys.stderr)
    notes = [
        f"{n} {what}" for n, what in ((len(report.reused), "reused"), (len(report.skipped), "skipped")) if n
    ]
    done = f"converted {len(report.trials)} trials, {report.frames} frames" + (
        f" ({', '.join(notes)})" if notes else ""
    )
    print(summary(done, started, report.root))
    if args.push_to_hub:
        from lerobot_dvrk.cli.push import push

        push(report.root, args.repo_id)
    return 0


def _check_trials(raw_dir: Path, trials: list[int] | None) -> None:
    available = list_trials(raw_dir)
    if not available:
        raise UsageError(
            f"--raw-dir {raw_dir} holds no trial folders (1/, 2/, ...): give the release's Data/"
        )
    missing = sorted(set(trials or ()) - set(available))
    if missing:
        raise UsageError(
            f"--trials {format_trials(missing)}: no such trial folder in {raw_dir} "
            f"(it holds trials {format_trials(available)})"
        )
