"""The loop rate of a policy driving the simulated dVRK through lerobot-rollout, six cameras served, with
the robot's default limits (late action: 2 periods), as `lerobot-dvrk closed-loop --ros` runs it.

    .venv/bin/python benchmarks/bench_rollout_rate.py --root <conversion> --trial 27 \
        --policy.path <recipe>/checkpoints/last/pretrained_model

The sim (`lerobot-dvrk sim`, all six cameras) and `lerobot-dvrk rollout` (the policy warmed up before
the robot connects, then one recorded episode) run in their own processes on a DDS domain of their
own, over loopback; `--cpus 0,1` pins both to those cores. The sim plays in step with the robot, so
the loop rate is the trial's samples over the time the sim took to serve them (from the first command
to the last sample answered), and every command is counted from the sim's log. Printed: that rate,
the commands received, whether lerobot-rollout finished or the robot stopped it (a late or refused
command: its message), and the machine and its load. Without --policy.path the recipe's architecture
(dvrk_lstm on the three left cameras at 32 px), freshly initialised, is saved and used. Target: 25 Hz,
no refused command.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import tempfile
from pathlib import Path

from bench_closed_loop import RECIPE
from fixtures import bench_dataset, make_policy_setup
from measure import load, machine

STOPPED = re.compile(r"(no new action within[^\n]*|CommandRefused[^\n]*|StaleData[^\n]*|refused[^\n]*)")


def fresh_recipe(root: Path, repo_id: str, folder: Path) -> Path:
    """The recipe's architecture, freshly initialised, saved as lerobot-train saves a checkpoint."""
    setup = make_policy_setup("dvrk_lstm", root, repo_id, **RECIPE)
    setup.policy.save_pretrained(folder)
    setup.preprocessor.save_pretrained(folder)
    setup.postprocessor.save_pretrained(folder)
    return folder


def sim_rate(log: Path) -> dict:
    """From the sim's log: samples served, commands received, and the rate over the trial."""
    events = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
    started = next((e["t"] for e in events if e["event"] == "started"), None)
    ended = next((e["t"] for e in events if e["event"] == "ended"), None)
    commands = [e for e in events if e["event"] == "servo_cp"]
    stamps = sorted({e["stamp_ns"] for e in commands if ended is None or e["t"] <= ended})
    last = ended if ended is not None else (commands[-1]["t"] if commands else started)
    span = (last - started) if started is not None and last is not None else 0.0
    return {"commands": len(stamps), "span_s": span, "finished": ended is not None, "goals": len(commands)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    parser.add_argument("--root", type=Path, help="a converted dataset (default: the 4-trial benchmark one)")
    parser.add_argument("--repo-id", default="local/dvrk_bench")
    parser.add_argument("--trial", type=int, default=None, help="the trial to serve (default: the first)")
    parser.add_argument("--policy.path", dest="policy", type=Path, default=None)
    parser.add_argument("--cpus", default=None, help="pin the sim and the rollout to these cores, e.g. 0,1")
    parser.add_argument("--domain", type=int, default=None, help="ROS domain (default: from the pid)")
    args = parser.parse_args()
    from lerobot_dvrk.evaluation.closed_loop_ros import RosClosedLoop, RosClosedLoopError
    from lerobot_dvrk.evaluation.replay_data import ReplayDataset

    if args.cpus:
        os.sched_setaffinity(0, {int(c) for c in args.cpus.split(",")})  # inherited by both processes
    root = bench_dataset(args.root, args.repo_id)
    data = ReplayDataset(root, repo_id=args.repo_id)
    trial = args.trial if args.trial is not None else data.trials[0]
    print(f"machine: {machine()}; cores used: {sorted(os.sched_getaffinity(0))}\ndataset: {root}\n{load()}")
    with tempfile.TemporaryDirectory(prefix="bench_rollout_") as work:
        policy = args.policy or fresh_recipe(root, args.repo_id, Path(work) / "policy")
        log = Path(work) / "sim.jsonl"
        ros = RosClosedLoop(
            data, Path(work), time_factor=1.0, domain=args.domain, sim_args=["--log", str(log)]
        )
        outcome = "lerobot-rollout finished the episode"
        try:
            ros.trial("bench", policy, trial)
        except RosClosedLoopError as err:
            outcome = f"stopped: {err}"
        output = (Path(work) / "bench" / f"trial_{trial:02d}" / "rollout.log").read_text()
        rate = sim_rate(log)
    stops = [line.strip() for line in output.splitlines() if STOPPED.search(line)][-3:]
    n = data.length(trial)
    hz = rate["commands"] / rate["span_s"] if rate["span_s"] > 0 else 0.0
    print(f"policy: {args.policy or 'dvrk_lstm at the recipe settings, freshly initialised'}")
    print(
        f"trial {trial} ({n} samples), six cameras: {rate['commands']} commands in {rate['span_s']:.2f} s = "
        f"{hz:.1f} Hz (target 25 Hz); trial served to its end: {rate['finished']}; {rate['goals']} goals"
    )
    print(f"{outcome}; the robot's stops and refusals: {stops or 'none'}\n{load()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
