"""`lerobot-dvrk rollout -- <lerobot-rollout arguments>`: LeRobot's own lerobot-rollout, with a dvrk
robot's merged state split for the dvrk policies.

lerobot-rollout hands a policy one `observation.state` holding every `*.pos` float of the robot; the
dvrk policies read arm 2's pose there and the setpoints beside it. This runs lerobot-rollout unchanged
but for one step put first in the policy's preprocessor (lerobot_dvrk.evaluation.robot_state), which
splits the robot's vector into the two, and the policy is warmed up before the robot connects
(robot_state.warm_up), so that its first command meets the robot's late-action limit. Everything after
`--` goes to lerobot-rollout as it is.
"""

from __future__ import annotations

import argparse

from lerobot_dvrk.cli.errors import UsageError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("rollout_args", nargs=argparse.REMAINDER, help="-- then lerobot-rollout's arguments")


def run(args: argparse.Namespace) -> int:
    rollout_args = list(args.rollout_args)
    if rollout_args[:1] == ["--"]:
        rollout_args = rollout_args[1:]
    if not any(a.startswith("--robot.type=") for a in rollout_args):
        raise UsageError("give lerobot-rollout's arguments after --, starting with --robot.type=dvrk")
    from lerobot_dvrk.core.lerobot_compat.robots import run_lerobot_rollout
    from lerobot_dvrk.evaluation.robot_state import SplitRobotStateStep, warm_up

    try:
        run_lerobot_rollout(rollout_args, first_steps=[SplitRobotStateStep()], before_inference=warm_up)
    except SystemExit as done:
        return int(done.code or 0)
    return 0
