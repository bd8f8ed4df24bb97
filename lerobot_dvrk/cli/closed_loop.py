"""`lerobot-dvrk closed-loop`: how far arm 2 drifts from the recorded trials when a policy drives it.

    lerobot-dvrk closed-loop --policy.path P [--policy.path P2 ...] --dataset.root D --episodes 26-30 \
        [--out O] [--ros]

runs every listed trial in closed loop on the simulated dVRK, in process (no sim to start by hand), for
each policy and for the closed-loop baselines, and prints and writes `metrics.json`, `results.md` and
`plots/` (lerobot_dvrk.evaluation.closed_loop_*). `--ros` drives the policies through the ROS sim and
lerobot-rollout instead (the path a real arm uses); the baselines stay in process.

    lerobot-dvrk closed-loop --rollout R --dataset.root D --trial T [--policy.path P]

scores a `lerobot-rollout` recording R made by hand against `lerobot-dvrk sim --trial T` (imported with
`import-recording`, or as lerobot-rollout wrote it: it is then imported into a temporary folder),
beside the policy's offline one-step figures (lerobot_dvrk.evaluation.closed_loop).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from lerobot_dvrk.cli.arguments import (
    add_threads_argument,
    lerobot_dataset,
    positive_float,
    pretrained_policy,
    trial_numbers,
)
from lerobot_dvrk.cli.errors import CliError, UsageError
from lerobot_dvrk.core.progress import summary
from lerobot_dvrk.core.trials import format_trials


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--dataset.root", dest="root", type=lerobot_dataset, required=True, help="the conversion"
    )
    parser.add_argument(
        "--policy.path",
        dest="policy",
        type=pretrained_policy,
        action="append",
        default=[],
        help="a pretrained_model folder; repeat it to compare policies (none: the baselines only)",
    )
    parser.add_argument(
        "--episodes",
        type=trial_numbers,
        default=None,
        help="trial numbers, e.g. 26-30 (default: the dataset's test split)",
    )
    parser.add_argument(
        "--baselines",
        default="hold,constant_velocity,repeat_last_step,recorded",
        help="closed-loop baselines beside the policies, comma-separated ('' for none)",
    )
    parser.add_argument(
        "--ros", action="store_true", help="drive the policies through the ROS sim and lerobot-rollout"
    )
    parser.add_argument(
        "--ros-arg",
        dest="ros_args",
        action="append",
        default=[],
        help="with --ros: one more lerobot-rollout argument (--ros-arg=--robot.safety.max_data_age_s=0.2)",
    )
    parser.add_argument(
        "--ros-time-factor",
        type=positive_float,
        default=3.0,
        help="with --ros: each episode this many times the trial's length (the sim waits for the robot)",
    )
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: closed_loop)")
    parser.add_argument("--no-plots", action="store_true")
    add_threads_argument(parser)
    parser.add_argument("--rollout", type=lerobot_dataset, default=None, help="score this rollout recording")
    parser.add_argument("--trial", type=int, default=None, help="with --rollout: the trial the sim served")


def run(args: argparse.Namespace) -> int:
    if args.rollout is not None:
        return _score_recording(args)
    started = time.monotonic()
    out = args.out or Path("closed_loop")
    if out.is_file():
        raise UsageError(f"--out {out} is a file: give a folder for the results")
    from lerobot_dvrk.evaluation.closed_loop_controllers import CLOSED_LOOP_BASELINES
    from lerobot_dvrk.evaluation.closed_loop_evaluate import evaluate_closed_loop, policy_label, write_outputs
    from lerobot_dvrk.evaluation.closed_loop_report import build_report, markdown
    from lerobot_dvrk.evaluation.evaluate import set_threads
    from lerobot_dvrk.evaluation.replay_data import ReplayDataset

    baselines = [b for b in args.baselines.split(",") if b]
    unknown = sorted(set(baselines) - set(CLOSED_LOOP_BASELINES))
    if unknown:
        raise UsageError(f"--baselines: unknown {unknown}; choose from {','.join(CLOSED_LOOP_BASELINES)}")
    if not args.policy and not baselines:
        raise UsageError("nothing to run: give --policy.path or --baselines")
    set_threads(args.threads)
    data = ReplayDataset(args.root)
    trials = args.episodes or data.test_trials()
    held = f"the dataset holds trials {format_trials(data.trials)}"
    if not trials:
        raise UsageError(f"{data.root} marks no trial as test split ({held}): choose them with --episodes")
    missing = sorted(set(trials) - set(data.trials))
    if missing:
        raise UsageError(f"--episodes {format_trials(missing)}: no such trial in {data.root} ({held})")
    policies: dict[str, Path] = {}
    for path in args.policy:
        policies[policy_label(path, list(policies))] = path
    policy_run = None
    if args.ros:
        from lerobot_dvrk.evaluation.closed_loop_ros import RosClosedLoop

        policy_run = RosClosedLoop(data, out / "ros", args.ros_args, args.ros_time_factor).run
    results = evaluate_closed_loop(policies, data, trials, baselines, policy_run)
    info = {
        "dataset": str(data.root),
        "trials": list(trials),
        "trials_spec": format_trials(trials),
        "path": "ros" if args.ros else "in_process",
        "policy_paths": {name: str(path) for name, path in policies.items()},
    }
    report = build_report(results, list(policies), info)
    write_outputs(report, results, out, plots=not args.no_plots)
    print(markdown(report), end="")
    print(summary(f"closed loop: {len(trials)} trials, {len(results)} predictors", started, out))
    return 0


def _score_recording(args: argparse.Namespace) -> int:
    started = time.monotonic()
    if args.trial is None:
        raise UsageError("--rollout needs --trial, the trial the sim served")
    if len(args.policy) > 1:
        raise UsageError("--rollout scores one policy: give --policy.path once")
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
        report = closed_loop_report(rollout, args.root, args.trial, (args.policy or [None])[0])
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
