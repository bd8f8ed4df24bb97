"""The dvrk_mtm teleoperator's ROS side: the MTM's pose, the follower's (to anchor on), the clutch.

Read only: a teleoperator publishes nothing.
"""

from __future__ import annotations

from lerobot_robot_dvrk.crtk import arm_topic
from lerobot_robot_dvrk.ros.session import RosSession
from lerobot_robot_dvrk.ros.topics import Topic, TopicReader


class MtmLink:
    def __init__(
        self,
        master: str,
        follower: str,
        namespace: str,
        pose_message: str,
        clutch_topic: str,
        domain_id: int | None,
        node_name: str = "lerobot_dvrk_mtm",
    ):
        self.session = RosSession(node_name, domain_id)
        self.master, self.follower = f"{master}/measured_cp", f"{follower}/measured_cp"
        self.clutch = "clutch" if clutch_topic else None
        topics = [
            Topic(self.master, arm_topic(namespace, master, "measured_cp"), "pose", pose_message),
            Topic(self.follower, arm_topic(namespace, follower, "measured_cp"), "pose", pose_message),
        ]
        if clutch_topic:
            topics.append(Topic("clutch", clutch_topic, "joy"))
        try:
            self.reader = TopicReader(self.session, topics)
        except Exception:
            self.session.close()
            raise

    @property
    def streams(self):
        return self.reader.streams

    def close(self) -> None:
        self.session.close()
