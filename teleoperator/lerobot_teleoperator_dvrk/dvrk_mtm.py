"""`DvrkMtm`, the LeRobot teleoperator of `--teleop.type=dvrk_mtm`: the dVRK's MTM as the source of arm 2's
commands.

Each `get_action` maps the MTM's latest `measured_cp` to the follower's pose for the next period (the
dvrk robot's action keys), or raises `StaleData` when the MTM pose is stale or stamped 0. While the
clutch is pressed the command is the follower's own measured pose (the arm holds where it is, whatever
was asked before); the relative mapping re-anchors on release, so releasing moves nothing. The clutch
is an event topic (the console publishes it on press and release): a message stamped 0 is refused,
there is no age limit. The dVRK console's own teleoperation of the follower must be off: the dvrk
robot is what commands it (docs/robot.md).
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from lerobot_dvrk.core.lerobot_compat.robots import (
    DeviceAlreadyConnectedError,
    DeviceNotConnectedError,
    Teleoperator,
)
from lerobot_robot_dvrk.features import ACTION_KEYS, action_dict
from lerobot_robot_dvrk.safety import StaleData
from lerobot_teleoperator_dvrk.config_dvrk_mtm import TELEOPERATOR_TYPE, DvrkMtmConfig
from lerobot_teleoperator_dvrk.mapping import MtmMapping

logger = logging.getLogger(__name__)


class DvrkMtm(Teleoperator):
    config_class = DvrkMtmConfig
    name = TELEOPERATOR_TYPE

    def __init__(self, config: DvrkMtmConfig):
        super().__init__(config)
        self.config = config
        self._link = None
        self._mapping = MtmMapping(config.mapping, config.scale, config.registration)
        self._clutched = False

    @property
    def action_features(self) -> dict:
        return dict.fromkeys(ACTION_KEYS, float)

    @property
    def feedback_features(self) -> dict:
        return {}

    @property
    def is_connected(self) -> bool:
        return self._link is not None

    @property
    def is_calibrated(self) -> bool:
        return True

    def calibrate(self) -> None:
        """Nothing to do: the dVRK console calibrates the MTM."""

    def configure(self) -> None:
        """Nothing to configure: the MTM is only read."""

    def connect(self, calibrate: bool = True) -> None:
        if self.is_connected:
            raise DeviceAlreadyConnectedError(f"{self} is already connected")
        from lerobot_robot_dvrk.ros import require_ros

        require_ros()
        from lerobot_robot_dvrk.ros.mtm_link import MtmLink

        config = self.config
        link = MtmLink(
            config.master,
            config.follower,
            config.namespace,
            config.pose_message,
            config.clutch_topic,
            config.domain_id,
        )
        wanted = [link.master] + ([link.follower] if config.mapping == "relative" else [])
        missing = [name for name in wanted if not link.streams[name].wait_first(config.connect_timeout_s)]
        if missing:
            link.close()
            raise ConnectionError(
                f"no message within {config.connect_timeout_s:g} s on {', '.join(missing)}: is the dVRK "
                f"console (or `lerobot-dvrk sim`) running on ROS domain {link.session.domain_id}?"
            )
        self._link = link
        self._mapping.release()
        logger.info("%s connected (%s mapping)", self, config.mapping)

    def get_action(self) -> dict[str, Any]:
        if self._link is None:
            raise DeviceNotConnectedError(f"{self} is not connected")
        streams = self._link.streams
        mtm = streams[self._link.master].fresh(self.config.max_data_age_s).value
        if self._clutch_pressed():
            self._clutched = True
            return action_dict(self._follower())
        if self._clutched or not self._mapping.engaged:
            self._clutched = False
            if self.config.mapping == "relative":
                self._mapping.engage(mtm, self._follower())
        return action_dict(self._mapping(mtm))

    def send_feedback(self, feedback: dict[str, Any]) -> None:
        """The MTM takes no feedback from here."""

    def disconnect(self) -> None:
        if self._link is None:
            raise DeviceNotConnectedError(f"{self} is not connected")
        link, self._link = self._link, None
        link.close()

    def _follower(self) -> np.ndarray:
        return self._link.streams[self._link.follower].fresh(self.config.max_data_age_s).value

    def _clutch_pressed(self) -> bool:
        if self._link.clutch is None:
            return False
        stream = self._link.streams[self._link.clutch]
        sample = stream.latest
        if sample is None:
            return False
        if sample.stamp_ns == 0:
            raise StaleData(f"{stream.name}: header stamp 0 (CRTK: invalid data): stopped commanding")
        return len(sample.value) > 0 and bool(sample.value[0])
