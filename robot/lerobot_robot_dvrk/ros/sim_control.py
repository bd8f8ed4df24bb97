"""Send a fault to a running simulated dVRK (`/dvrk_sim/fault`, see `sim_node`): how the tests and a lab
trying the robot's watchdog stop or corrupt one of its streams."""

from __future__ import annotations

import time

from std_msgs.msg import String

from lerobot_robot_dvrk.ros.session import RosSession
from lerobot_robot_dvrk.ros.sim_node import FAULT_TOPIC


class SimControl:
    """A publisher on the sim's fault topic, connected once the sim subscribes to it."""

    def __init__(self, domain_id: int | None = None, timeout_s: float = 10.0):
        self.session = RosSession("dvrk_sim_control", domain_id)
        self._publisher = self.session.node.create_publisher(String, FAULT_TOPIC, 10)
        deadline = time.monotonic() + timeout_s
        while self._publisher.get_subscription_count() == 0:
            if time.monotonic() > deadline:
                self.session.close()
                raise TimeoutError(
                    f"no simulated dVRK listens on {FAULT_TOPIC} (ROS domain {self.session.domain_id})"
                )
            time.sleep(0.05)

    def send(self, fault: str) -> None:
        """`freeze PSM2/measured_cp`, `zero_stamp camera p1_left`, `clear`, ..."""
        self._publisher.publish(String(data=fault))

    def close(self) -> None:
        self.session.close()
