"""What a LeRobot robot or teleoperator plugin is made of: the base classes, their config registries,
the camera configs and factory, the errors LeRobot's own devices raise.

The same names in every supported LeRobot release. The robot plugin (`lerobot_robot_dvrk`) and the
teleoperator plugin (`lerobot_teleoperator_dvrk`) import LeRobot only through this module.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

from lerobot.cameras.camera import Camera
from lerobot.cameras.configs import CameraConfig
from lerobot.cameras.utils import make_cameras_from_configs
from lerobot.robots.config import RobotConfig
from lerobot.robots.robot import Robot
from lerobot.teleoperators.config import TeleoperatorConfig
from lerobot.teleoperators.teleoperator import Teleoperator
from lerobot.utils.errors import DeviceAlreadyConnectedError, DeviceNotConnectedError

__all__ = [
    "Camera",
    "CameraConfig",
    "DeviceAlreadyConnectedError",
    "DeviceNotConnectedError",
    "Robot",
    "RobotConfig",
    "Teleoperator",
    "TeleoperatorConfig",
    "make_cameras_from_configs",
    "robot_types",
    "run_lerobot_rollout",
    "teleoperator_types",
]


def robot_types() -> list[str]:
    """The `--robot.type` names registered in this process."""
    return sorted(RobotConfig.get_known_choices())


def teleoperator_types() -> list[str]:
    """The `--teleop.type` names registered in this process."""
    return sorted(TeleoperatorConfig.get_known_choices())


def run_lerobot_rollout(
    rollout_args: Sequence[str], first_steps: Sequence = (), before_inference: Callable | None = None
) -> None:
    """Run lerobot-rollout's `main` on `rollout_args`, the policy's preprocessor led by `first_steps`.

    The processor factory is the one hook lerobot-rollout has (0.6 and 0.7 build the policy's
    processors with `lerobot.rollout.context.make_pre_post_processors`). `before_inference(policy,
    preprocessor, postprocessor, dataset_features, task)` is called once the policy and its processors
    are made, before the robot connects (both releases then build the inference engine through
    `lerobot.rollout.context.create_inference_engine`).
    """
    from lerobot.rollout import context
    from lerobot.scripts import lerobot_rollout

    make = context.make_pre_post_processors
    create_engine = context.create_inference_engine

    def make_pre_post_processors(*args, **kwargs):
        preprocessor, postprocessor = make(*args, **kwargs)
        preprocessor.steps = [*first_steps, *preprocessor.steps]
        return preprocessor, postprocessor

    def create_inference_engine(*args, **kwargs):
        if before_inference is not None:
            before_inference(
                kwargs["policy"],
                kwargs["preprocessor"],
                kwargs["postprocessor"],
                kwargs["dataset_features"],
                kwargs["task"],
            )
        return create_engine(*args, **kwargs)

    context.make_pre_post_processors = make_pre_post_processors
    context.create_inference_engine = create_inference_engine
    sys.argv = ["lerobot-rollout", *rollout_args]
    try:
        lerobot_rollout.main()
    finally:
        context.make_pre_post_processors = make
        context.create_inference_engine = create_engine
