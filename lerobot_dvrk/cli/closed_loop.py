"""`lerobot-dvrk closed-loop --rollout R --dataset.root D --trial T [--policy.path P]`: how far a policy's
commands drift from the trial when it drives the simulated dVRK, beside its offline one-step figures.

R is a `lerobot-rollout` recording made against `lerobot-dvrk sim --trial T` (imported with
`import-recording`, or as lerobot-rollout wrote it: it is then imported into a temporary folder).
Prints a table (lerobot_dvrk.evaluation.closed_loop); `--out` also writes it with a JSON of the figures.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from lerobot_dvrk.cli.arguments import lerobot_dataset, pretrained_policy
from lerobot_dvrk.cli.errors import CliError
from lerobot_dvrk.core.progress import summary


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--rollout", type=lerobot_dataset, required=True, help="the rollout's recording")
    parser.add_argument(
        "--dataset.root", dest="root", type=lerobot_dataset, required=True, help="the conversion"
    )
    parser.add_argument("--trial", type=int, required=True, help="the trial the sim served")
    parser.add_argument("--policy.path", dest="policy", type=pretrained_policy, default=None)
    parser.add_argument(
        "--out", type=Path, default=None, help="write closed_loop.md and closed_loop.json here"
    )


def run(args: argparse.Namespace) -> int:
    started = time.monotonic()
    from lerobot_dvrk.core.schema import SOURCE_TRIAL
    from lerobot_dvrk.evaluation.closed_loop import closed_loop_report, markdown

    features = json.loads((args.rollout / "meta" / "info.json").read_text())["features"]
    with tempfile.TemporaryDirectory(prefix="closed_loop_") as work:
        rollout = args.rollout
        if SOURCE_TRIAL not in features:
            from lerobot_robot_dvrk.recording.rewrite import RecordingError, rewrite_recording

            try:
                rollout = rewrite_recording(args.rollout, Path(work) / "imported").root
            except RecordingError as err:
                raise CliError(str(err)) from err
        report = closed_loop_report(rollout, args.root, args.trial, args.policy)
    table = markdown(report)
    print(table, end="")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "closed_loop.md").write_text(table)
        (args.out / "closed_loop.json").write_text(json.dumps(report, indent=2) + "\n")
    print(
        summary(
            f"closed loop: {len(report['closed_loop'])} episode(s) of trial {args.trial}", started, args.out
        )
    )
    return 0
