"""`--robot.type=dvrk`: a da Vinci Research Kit driven from LeRobot over ROS 2 (CRTK topics).

LeRobot imports this distribution (`lerobot_robot_dvrk`) at start-up, which registers the robot type;
`lerobot-record --robot.type=dvrk ...` then finds `Dvrk` beside its config. ROS 2 is imported only when a
robot connects (`lerobot_robot_dvrk.ros`), so this package imports without the ROS wheels.
"""

from lerobot_robot_dvrk.config_dvrk import DvrkConfig
from lerobot_robot_dvrk.dvrk import Dvrk
from lerobot_robot_dvrk.safety import (
    CommandRefused,
    DvrkSafetyConfig,
    Interrupted,
    MeasuredJump,
    SafetyError,
    StaleData,
)

__all__ = [
    "CommandRefused",
    "Dvrk",
    "DvrkConfig",
    "DvrkSafetyConfig",
    "Interrupted",
    "MeasuredJump",
    "SafetyError",
    "StaleData",
]
