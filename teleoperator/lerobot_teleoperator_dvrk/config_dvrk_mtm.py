"""`--teleop.type=dvrk_mtm`: a dVRK master tool manipulator (MTM) read over ROS 2 as a LeRobot teleoperator.

Its action is the dvrk robot's: arm 2's pose for the next period (`x.pos` ... `qw.pos`), mapped from the
MTM's `measured_cp`. Importing this module registers the type (LeRobot imports the package at start-up).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot_dvrk.core.lerobot_compat.robots import TeleoperatorConfig
from lerobot_robot_dvrk.crtk import POSE_MESSAGES

TELEOPERATOR_TYPE = "dvrk_mtm"
MAPPINGS = ("absolute", "relative")


def _identity() -> list[float]:
    return [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]


@TeleoperatorConfig.register_subclass(TELEOPERATOR_TYPE)
@dataclass
class DvrkMtmConfig(TeleoperatorConfig):
    """How the MTM's pose becomes a command for the follower arm.

    Args:
        master: the MTM whose `measured_cp` is read.
        follower: the arm the commands are for (read in the relative mapping, to anchor on it).
        namespace: a prefix before the arm names.
        pose_message: "PoseStamped" (dVRK >= 2.2) or "TransformStamped" (2.0-2.1).
        mapping: "absolute": the command is `registration` applied to the MTM pose, its position scaled
            by `scale` (with the defaults: the MTM's pose as it is, the case of the simulated dVRK, whose
            MTM replays the trial's commands in the follower's frame); "relative": the follower moves by
            the MTM's motion since the operator engaged (the first action, and each release of the
            clutch), scaled and rotated by `registration`, so that engaging never moves it.
        scale: MTM motion -> follower motion (the dVRK's teleoperation uses 0.2 to 0.5).
        registration: the MTM's base frame in the follower's base frame [x, y, z, qx, qy, qz, qw].
        clutch_topic: `sensor_msgs/Joy` whose first button is the clutch: while pressed the command holds,
            on release the relative mapping re-anchors. "" for none.
        max_data_age_s: the MTM pose may be this old (from when its stamp last changed).
        connect_timeout_s: how long `connect` waits for the MTM's first message.
        domain_id: the ROS 2 domain; None uses $ROS_DOMAIN_ID (0 when unset).
    """

    master: str = "MTMR"
    follower: str = "PSM2"
    namespace: str = ""
    pose_message: str = "PoseStamped"
    mapping: str = "absolute"
    scale: float = 1.0
    registration: list[float] = field(default_factory=_identity)
    clutch_topic: str = "/console/clutch"
    max_data_age_s: float = 0.1
    connect_timeout_s: float = 5.0
    domain_id: int | None = None

    def __post_init__(self) -> None:
        if self.mapping not in MAPPINGS:
            raise ValueError(f"unknown mapping {self.mapping!r}: use one of {', '.join(MAPPINGS)}")
        if self.pose_message not in POSE_MESSAGES:
            raise ValueError(
                f"unknown pose_message {self.pose_message!r}: use one of {', '.join(POSE_MESSAGES)}"
            )
        if not self.scale > 0:
            raise ValueError(f"scale must be positive, got {self.scale}")
        if len(self.registration) != 7:
            raise ValueError(f"registration is a pose [x, y, z, qx, qy, qz, qw], got {self.registration}")
