"""`lerobot-dvrk validate ROOT`: every check a converted dataset must pass (lerobot_dvrk_conversion.validate).

The problems found are listed on stdout, then one error line says how many; exit 1 when there are any.
Notes (what the dataset lacks, e.g. the files LeRobot's dataset tools drop, and what still works) are
listed too, and do not fail it.
"""

from __future__ import annotations

import argparse
import json
import time

from lerobot_dvrk.cli.arguments import lerobot_dataset
from lerobot_dvrk.cli.errors import CliError
from lerobot_dvrk.core.progress import summary


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("root", type=lerobot_dataset, help="dataset folder (the one holding meta/info.json)")
    parser.add_argument("--repo-id", help="repo id to load it under (default: local/<folder name>)")
    parser.add_argument(
        "--packets-only",
        action="store_true",
        help="count video frames from the container's packets instead of decoding every frame (fast)",
    )


def run(args: argparse.Namespace) -> int:
    started = time.monotonic()
    from lerobot_dvrk_conversion.validate import validate_dataset

    validation = validate_dataset(args.root, args.repo_id, decode_all=not args.packets_only)
    for note in validation.notes:
        print(f"  note: {note}")
    for problem in validation.problems:
        print(f"  - {problem}")
    if validation.problems:
        raise CliError(f"{args.root}: {len(validation.problems)} problem(s), listed above")
    info = json.loads((args.root / "meta" / "info.json").read_text())
    counted = "packets" if args.packets_only else "decoded frames"
    done = f"valid: {info['total_episodes']} episodes, {info['total_frames']} frames, {counted} checked"
    if validation.notes:
        done += f" ({len(validation.notes)} note(s) above)"
    print(summary(done, started, args.root))
    return 0
