"""`lerobot-dvrk import-recording RECORDING OUT`: a dvrk robot's recording with the release's features.

RECORDING is what `lerobot-record --robot.type=dvrk ...` or `lerobot-rollout --robot.type=dvrk ...`
wrote; OUT (a new folder) gets the same episodes with exactly the features of `lerobot-dvrk convert`
(lerobot_robot_dvrk.recording.rewrite says how each is filled), so that LeRobot merges it with a
conversion and a policy trained on one reads the other. The result is loaded back with LeRobot and its
features compared with the release's before the command reports success.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from lerobot_dvrk.cli.arguments import lerobot_dataset
from lerobot_dvrk.cli.errors import CliError, UsageError
from lerobot_dvrk.core.progress import summary


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recording", type=lerobot_dataset, help="the recording's dataset folder")
    parser.add_argument("out", type=Path, help="a new folder for the rewritten dataset")
    parser.add_argument("--repo-id", default=None, help="its repo id (default local/<OUT name>)")


def run(args: argparse.Namespace) -> int:
    started = time.monotonic()
    out: Path = args.out
    if out.exists():
        raise UsageError(f"{out} exists: give a new folder")
    if not out.parent.is_dir():
        raise UsageError(f"{out.parent}: no such folder")
    try:
        from lerobot_robot_dvrk.recording.check import check_rewritten
        from lerobot_robot_dvrk.recording.rewrite import RecordingError, rewrite_recording
    except ImportError as err:
        raise UsageError(f"the robot plugin is not installed ({err}): pip install -e robot") from err
    try:
        result = rewrite_recording(args.recording, out, repo_id=args.repo_id)
    except RecordingError as err:
        raise CliError(str(err)) from err
    problems = check_rewritten(out, repo_id=args.repo_id)
    if problems:
        raise CliError(f"{out}: " + "; ".join(problems))
    done = f"imported {result.episodes} episode(s), {result.frames} frames with the release's features"
    print(summary(done, started, out))
    return 0
