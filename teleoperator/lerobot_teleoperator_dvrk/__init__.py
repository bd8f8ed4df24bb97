"""`--teleop.type=dvrk_mtm`: a dVRK master tool manipulator (MTM) as a LeRobot teleoperator, over ROS 2.

LeRobot imports this distribution (`lerobot_teleoperator_dvrk`) at start-up, which registers the type;
ROS 2 is imported only when the teleoperator connects (through `lerobot_robot_dvrk.ros`).
"""

from lerobot_teleoperator_dvrk.config_dvrk_mtm import DvrkMtmConfig
from lerobot_teleoperator_dvrk.dvrk_mtm import DvrkMtm

__all__ = ["DvrkMtm", "DvrkMtmConfig"]
