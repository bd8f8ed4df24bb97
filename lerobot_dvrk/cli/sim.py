"""`lerobot-dvrk sim --dataset.root OUT --trial 27`: a simulated dVRK serving one converted trial on ROS 2.

It publishes the CRTK topics of PSM1, PSM2 and MTMR and the six camera topics a dvrk robot reads:
arm 1 and the cameras replay the trial, the MTM replays arm 2's recorded commands, and arm 2 follows
the `servo_cp` it is sent the way the recorded arm did (lerobot_robot_dvrk.sim). It runs until Ctrl-C
(or `--duration`), and prints the LeRobot commands to drive it with.
"""

from __future__ import annotations

import argparse
import signal
import threading
import time
from pathlib import Path

from lerobot_dvrk.cli.arguments import lerobot_dataset, positive_float
from lerobot_dvrk.cli.errors import UsageError
from lerobot_dvrk.core.progress import summary

EPISODE_MARGIN_S = 0.5
"""LeRobot records until an episode's time is reached; half a period short of the trial's length
records exactly its samples whatever the loop's jitter."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--dataset.root", dest="root", type=lerobot_dataset, required=True, help="a converted dataset"
    )
    parser.add_argument(
        "--dataset.repo_id", dest="repo_id", default=None, help="its repo id (default local/<folder>)"
    )
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--trial", type=int, help="the d-lfd trial to serve")
    which.add_argument("--episode", type=int, help="or the episode index to serve")
    parser.add_argument(
        "--domain-id", type=int, default=None, help="ROS 2 domain (default: $ROS_DOMAIN_ID or 0)"
    )
    parser.add_argument("--controlled-arm", default="PSM2")
    parser.add_argument("--observed-arm", default="PSM1")
    parser.add_argument("--master", default="MTMR", help="the MTM whose topics replay arm 2's commands")
    parser.add_argument("--namespace", default="", help="a prefix before the arm names")
    parser.add_argument(
        "--pose-message",
        default="PoseStamped",
        choices=("PoseStamped", "TransformStamped"),
        help="as dVRK 2.2+ / 2.0-2.1",
    )
    parser.add_argument("--no-cameras", action="store_true", help="serve the kinematics only")
    parser.add_argument(
        "--restart-after",
        type=positive_float,
        default=0.25,
        help="rewind to the first sample once no command came for this long (s, default 0.25): the "
        "pause between two of LeRobot's episodes",
    )
    parser.add_argument(
        "--cap-mm",
        type=float,
        default=0.2,
        help="arm 2's setpoint is kept within this distance of its measured position (the recorded "
        "teleoperation's cap; 0: none; default 0.2)",
    )
    parser.add_argument("--log", type=Path, default=None, help="write every event as a JSON line here")
    parser.add_argument("--duration", type=positive_float, default=None, help="stop after this many seconds")


def run(args: argparse.Namespace) -> int:
    started = time.monotonic()
    try:
        from lerobot_robot_dvrk.ros import ros_missing
    except ImportError as err:
        raise UsageError(f"the robot plugin is not installed ({err}): pip install -e robot") from err
    missing = ros_missing()
    if missing:
        raise UsageError(missing)
    if args.log is not None and not args.log.parent.is_dir():
        raise UsageError(f"--log {args.log}: no folder {args.log.parent}")
    from lerobot_dvrk.core.schema import FPS
    from lerobot_robot_dvrk.ros.sim_node import SimNode
    from lerobot_robot_dvrk.sim.simulator import Simulator
    from lerobot_robot_dvrk.sim.trial import load_trial

    try:
        trial = load_trial(args.root, trial=args.trial, episode=args.episode, repo_id=args.repo_id)
    except ValueError as err:
        raise UsageError(str(err)) from err
    simulator = Simulator(trial, FPS, args.restart_after, args.cap_mm / 1000.0 if args.cap_mm > 0 else None)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    node = SimNode(
        simulator,
        domain_id=args.domain_id,
        controlled_arm=args.controlled_arm,
        observed_arm=args.observed_arm,
        master=args.master,
        namespace=args.namespace,
        pose_message_type=args.pose_message,
        cameras=not args.no_cameras,
        log_path=args.log,
    )
    episode_s = (len(trial) - EPISODE_MARGIN_S) / FPS
    name = f"trial {trial.trial}" if trial.trial > 0 else f"episode {trial.episode_index}"
    print(
        f"sim: {name}, {len(trial)} samples ({trial.duration_s:.2f} s), arm 2 follow gain "
        f"{simulator.model.gain:.3f} a sample; ROS domain {node.domain_id}: {args.observed_arm}, "
        f"{args.controlled_arm}, {args.master}{'' if args.no_cameras else ', six cameras'}",
        flush=True,
    )
    print(
        f"sim: waiting for the first servo_cp; each episode of {len(trial)} samples: "
        f"--dataset.episode_time_s={episode_s:.2f} --dataset.fps={FPS}",
        flush=True,
    )
    deadline = None if args.duration is None else time.monotonic() + args.duration
    try:
        while not stop.wait(0.2):
            if deadline is not None and time.monotonic() >= deadline:
                break
    finally:
        node.close()
    print(
        summary(
            f"sim served {name}: {simulator.timeline.episodes_started} episode(s), "
            f"{simulator.commands} goals ({simulator.beyond_cap} beyond the cap), "
            f"{node.violations} servo_cp to other arms",
            started,
            None,
        ),
        flush=True,
    )
    return 0
