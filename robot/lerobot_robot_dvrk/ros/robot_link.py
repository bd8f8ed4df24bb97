"""The robot's ROS side: its node, the CRTK topics and cameras it reads, its one `servo_cp` publisher.

Only the controlled arm gets a publisher; nothing is published until the robot sends a command.
"""

from __future__ import annotations

from lerobot_robot_dvrk.config_dvrk import DvrkConfig
from lerobot_robot_dvrk.crtk import arm_topic, image_topic
from lerobot_robot_dvrk.ros.session import RosSession
from lerobot_robot_dvrk.ros.topics import Topic, TopicReader, pose_publisher


def stream_names(config: DvrkConfig) -> dict[str, str]:
    """Role -> stream name: `measured2`, `setpoint2`, `measured1`, `setpoint1`, `joints1`, `joints2`."""
    names = {
        "measured2": f"{config.controlled_arm}/measured_cp",
        "setpoint2": f"{config.controlled_arm}/setpoint_cp",
        "measured1": f"{config.observed_arm}/measured_cp",
        "setpoint1": f"{config.observed_arm}/setpoint_cp",
    }
    if config.read_joints:
        names["joints1"] = f"{config.observed_arm}/measured_js"
        names["joints2"] = f"{config.controlled_arm}/measured_js"
    return names


def camera_stream_name(camera: str) -> str:
    return f"camera {camera}"


class RobotLink:
    """Subscriptions and the servo publisher of one connected dvrk robot."""

    def __init__(self, config: DvrkConfig, node_name: str = "lerobot_dvrk_robot"):
        self.config = config
        self.session = RosSession(node_name, config.domain_id)
        try:
            topics = [
                Topic(name, arm_topic(config.namespace, *name.split("/")), kind, config.pose_message)
                for name, kind in (
                    (n, "joints" if n.endswith("measured_js") else "pose")
                    for n in stream_names(config).values()
                )
            ]
            kind = "compressed_image" if config.image_transport == "compressed" else "image"
            topics += [
                Topic(camera_stream_name(camera), image_topic(topic, config.image_transport), kind)
                for camera, topic in config.image_topics.items()
            ]
            self.reader = TopicReader(self.session, topics)
            self.servo_topic = arm_topic(config.namespace, config.controlled_arm, "servo_cp")
            self.publish_servo = pose_publisher(self.session, self.servo_topic)
        except Exception:
            self.session.close()
            raise

    @property
    def streams(self):
        return self.reader.streams

    def close(self) -> None:
        self.session.close()
