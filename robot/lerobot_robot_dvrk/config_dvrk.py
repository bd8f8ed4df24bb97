"""`--robot.type=dvrk`: the configuration of a dVRK 2.x driven over ROS 2 through its CRTK topics.

Importing this module registers the type with LeRobot (the package `__init__` imports it, and LeRobot's
console scripts import the package at start-up). Every topic name has a default: the controlled arm
(arm 2 of the dataset) `PSM2`, the observed arm (arm 1) `PSM1`, six raw image topics named for the
dataset's cameras; `docs/robot.md` lists them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot_dvrk.core.lerobot_compat.robots import CameraConfig, RobotConfig
from lerobot_dvrk.core.schema import CAMERAS, FPS
from lerobot_robot_dvrk.crtk import IMAGE_TRANSPORTS, POSE_MESSAGES, default_image_topics
from lerobot_robot_dvrk.safety import DvrkSafetyConfig

ROBOT_TYPE = "dvrk"


@RobotConfig.register_subclass(ROBOT_TYPE)
@dataclass
class DvrkConfig(RobotConfig):
    """A dVRK seen as the dataset sees it: arm 2 commanded, arm 1 observed, six cameras.

    Args:
        controlled_arm: the arm `servo_cp` goes to (the dataset's arm 2, the tissue grasper).
        observed_arm: the arm only read (arm 1, the needle driver on its own trajectory).
        namespace: a prefix before the arm names, for a lab that remaps the dVRK's topics.
        pose_message: "PoseStamped" (dVRK >= 2.2) or "TransformStamped" (2.0-2.1), for `measured_cp` and
            `setpoint_cp`; `servo_cp` is always sent as PoseStamped.
        read_joints: also read both arms' `measured_js` (the dataset's joint features).
        image_topics: camera name (the dataset's p1_left ... p3_right) -> its `sensor_msgs/Image` topic.
            `{}` for none.
        image_transport: "raw" (sensor_msgs/Image) or "compressed" (CompressedImage on `<topic>/compressed`).
        cameras: LeRobot camera configs (e.g. `{p1_left: {type: opencv, ...}}`) for cameras not on ROS;
            a name may not be in both.
        fps: the control rate the robot is driven at (LeRobot's `--dataset.fps` / `--fps`); it times the
            servo stream and the watchdog.
        servo_rate_hz: `servo_cp` goals per second while streaming toward a command; 0 sends each command
            as one goal.
        segment_fraction: the part of a control period the stream takes to reach each command.
        connect_timeout_s: how long `connect` waits for every topic's first message.
        domain_id: the ROS 2 domain; None uses $ROS_DOMAIN_ID (0 when unset), as ROS does.
        safety: the limits (`DvrkSafetyConfig`), e.g. `--robot.safety.max_step_m=0.0002`.
    """

    controlled_arm: str = "PSM2"
    observed_arm: str = "PSM1"
    namespace: str = ""
    pose_message: str = "PoseStamped"
    read_joints: bool = True
    image_topics: dict[str, str] = field(default_factory=default_image_topics)
    image_transport: str = "raw"
    cameras: dict[str, CameraConfig] = field(default_factory=dict)
    fps: int = FPS
    servo_rate_hz: float = 500.0
    segment_fraction: float = 0.5
    connect_timeout_s: float = 5.0
    domain_id: int | None = None
    safety: DvrkSafetyConfig = field(default_factory=DvrkSafetyConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.pose_message not in POSE_MESSAGES:
            raise ValueError(
                f"unknown pose_message {self.pose_message!r}: use one of {', '.join(POSE_MESSAGES)}"
            )
        if self.image_transport not in IMAGE_TRANSPORTS:
            raise ValueError(
                f"unknown image_transport {self.image_transport!r}: use one of {', '.join(IMAGE_TRANSPORTS)}"
            )
        both = sorted(set(self.image_topics) & set(self.cameras))
        if both:
            raise ValueError(
                f"camera(s) {both} are given both as image_topics and as cameras: give each once"
            )
        if self.controlled_arm == self.observed_arm:
            raise ValueError(f"controlled_arm and observed_arm are both {self.controlled_arm!r}")
        if self.fps <= 0 or self.servo_rate_hz < 0 or not 0 < self.segment_fraction <= 1:
            raise ValueError(
                "need fps > 0, servo_rate_hz >= 0 and 0 < segment_fraction <= 1, got "
                f"{self.fps}, {self.servo_rate_hz}, {self.segment_fraction}"
            )

    @property
    def period_s(self) -> float:
        return 1.0 / self.fps

    @property
    def camera_names(self) -> list[str]:
        """Every camera of the observation, in the dataset's order, then any others."""
        names = [*self.image_topics, *self.cameras]
        return sorted(names, key=lambda c: (CAMERAS.index(c) if c in CAMERAS else len(CAMERAS), c))
