"""Observation-to-command latency of the dvrk robot against the simulated dVRK on loopback, at 25 Hz.

    .venv/bin/python benchmarks/bench_robot_latency.py                      # 60 s each: kinematics, cameras
    .venv/bin/python benchmarks/bench_robot_latency.py --seconds 10 --modes cameras

`lerobot-dvrk sim` serves one converted episode in a subprocess (its own DDS domain, loopback only); this
process runs the robot and the dvrk_mtm teleoperator the way lerobot-record runs them: every tick
`get_observation`, the MTM's action, `send_action`, on a 25 Hz schedule of absolute deadlines.

- latency: from the publication of the newest message an observation used (a camera frame, or an arm's
  state) to the arrival at the sim of the first `servo_cp` goal of the command it led to: both ends on
  the wall clock of this machine (header stamps and the sim's arrival times);
- missed ticks: periods in which no command went out (the gaps between consecutive commands, in whole
  periods beyond the first; a tick the watchdog refused counts as missed);
- skipped or repeated frames: consecutive observations whose frames are not consecutive samples of the
  trial (the sim logs which sample each frame shows);
- watchdog stops: ticks the robot refused because a stream went stale (the next tick starts again from
  fresh data); each is printed with what went stale.

"kinematics": the robot reads no camera (`image_topics={}`) and the sim publishes none; "cameras": the
six cameras at the dataset's size. Targets: p99 <= 10 ms kinematics only, <= 40 ms (one tick) with the
cameras, no missed tick. Figures go to docs/robot.md with the command that printed them.
"""

from __future__ import annotations

import argparse
import bisect
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from fixtures import bench_dataset
from measure import REPO_ROOT, load, machine

sys.path.insert(0, str(REPO_ROOT / "tests"))  # the simulated dVRK and DDS domains the robot tests use

PERIOD_S = 0.04


def run_mode(root: Path, episode: int, seconds: float, cameras: bool, work: Path) -> dict:
    from helpers.ros import SimProcess, ros_domain

    from lerobot_robot_dvrk import Dvrk, DvrkConfig, SafetyError
    from lerobot_teleoperator_dvrk import DvrkMtm, DvrkMtmConfig

    with ros_domain() as domain:
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        log = work / f"sim-{'cameras' if cameras else 'kinematics'}.jsonl"
        sim = SimProcess(root, episode, domain, log, *([] if cameras else ["--no-cameras"]))
        sim.wait_ready(180)
        config = DvrkConfig(domain_id=domain, **({} if cameras else {"image_topics": {}}))
        robot, teleop = Dvrk(config), DvrkMtm(DvrkMtmConfig(domain_id=domain))
        ticks, stops = [], []
        try:
            teleop.connect()
            robot.connect()
            start = time.monotonic() + 0.5
            i = 0
            while True:
                deadline = start + i * PERIOD_S
                if deadline - start >= seconds:
                    break
                if (delay := deadline - time.monotonic()) > 0:
                    time.sleep(delay)
                try:
                    robot.get_observation()
                    stamps = robot.last_observation_info["stamps_ns"]
                    action = teleop.get_action()
                    sending_ns = time.time_ns()
                    robot.send_action(action)
                except SafetyError as err:
                    stops.append(str(err))
                    print(f"  watchdog stop at {deadline - start:.2f} s: {err}", flush=True)
                    i += 1
                    continue
                sent = time.monotonic()
                ticks.append(
                    {
                        "deadline": deadline,
                        "sent": sent,
                        "sending_ns": sending_ns,
                        "newest_ns": max(stamps.values()),
                        "frame_ns": stamps.get("p1_left"),
                    }
                )
                i += 1
        finally:
            if robot.is_connected:
                robot.disconnect()
            if teleop.is_connected:
                teleop.disconnect()
            time.sleep(0.3)
            sim.stop()
    events = [json.loads(line) for line in log.read_text().splitlines()]
    return {**summarize(ticks, events, cameras), "watchdog_stops": len(stops)}


def summarize(ticks: list[dict], events: list[dict], cameras: bool) -> dict:
    goals = sorted((e["stamp_ns"], e["received_ns"]) for e in events if e["event"] == "servo_cp")
    stamps = [g[0] for g in goals]
    latencies = []
    for tick in ticks:
        first = bisect.bisect_left(stamps, tick["sending_ns"])
        if first < len(goals):
            latencies.append((goals[first][1] - tick["newest_ns"]) / 1e6)
    sent = np.array([t["sent"] for t in ticks])
    missed = int(np.sum(np.maximum(np.round(np.diff(sent) / PERIOD_S) - 1, 0)))
    result = {
        "mode": "cameras" if cameras else "kinematics",
        "ticks": len(ticks),
        "latency_ms": {
            "p50": float(np.percentile(latencies, 50)),
            "p99": float(np.percentile(latencies, 99)),
            "max": float(np.max(latencies)),
        },
        "missed_ticks": missed,
        "goals_per_command": len(goals) / max(1, len(ticks)),
    }
    if cameras:
        sample_of = {e["stamp_ns"]: e["sample"] for e in events if e["event"] == "frame"}
        samples = np.array([sample_of.get(t["frame_ns"], -1) for t in ticks])
        last = samples.max()
        pairs = [(a, b) for a, b in zip(samples[:-1], samples[1:], strict=True) if 0 <= a < last and b >= 0]
        # while the trial plays (the sim then holds its last sample, and rewinds after a pause)
        result["frames_skipped"] = sum(1 for a, b in pairs if b > a + 1)
        result["frames_repeated"] = sum(1 for a, b in pairs if b == a)
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    parser.add_argument("--root", type=Path, help="a converted dataset (default: the 4-trial benchmark one)")
    parser.add_argument("--repo-id", default="local/dvrk_bench")
    parser.add_argument("--episode", type=int, default=0, help="the episode the sim serves")
    parser.add_argument("--seconds", type=float, default=60.0, help="how long each mode runs")
    parser.add_argument("--modes", default="kinematics,cameras")
    args = parser.parse_args()
    from lerobot_robot_dvrk.ros import ros_missing

    if (missing := ros_missing()) is not None:
        print(f"cannot benchmark: {missing}")
        return 1
    root = bench_dataset(args.root, args.repo_id)
    print(f"machine: {machine()}")
    print(f"before: {load()}")
    with tempfile.TemporaryDirectory(
        prefix="bench_robot_", delete=os.environ.get("BENCH_KEEP") is None
    ) as work:
        for mode in args.modes.split(","):
            result = run_mode(root, args.episode, args.seconds, mode == "cameras", Path(work))
            lat = result["latency_ms"]
            line = (
                f"{result['mode']:>10}: {result['ticks']} ticks in {args.seconds:g} s, obs-to-command "
                f"p50 {lat['p50']:.2f} ms, p99 {lat['p99']:.2f} ms, max {lat['max']:.2f} ms; "
                f"missed ticks {result['missed_ticks']}; {result['goals_per_command']:.1f} goals a command"
            )
            if "frames_skipped" in result:
                line += f"; frames skipped {result['frames_skipped']}, repeated {result['frames_repeated']}"
            line += f"; watchdog stops {result['watchdog_stops']}"
            print(line, flush=True)
            print(f"after {result['mode']}: {load()}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
