"""`Dvrk`, the LeRobot robot of `--robot.type=dvrk`: a dVRK 2.x over ROS 2, observed and commanded as the
dataset records it.

Observation (every float named `*.pos`, see `features`): arm 2's measured pose, its setpoint, the
setpoint flag, arm 1's measured pose and setpoint, both arms' joints (with `read_joints`), and the six
camera frames at the dataset's 310x244. Action: arm 2's pose for the next period, sent as `servo_cp`
goals streamed toward it after the limits of `safety`.

What the robot guarantees, whoever drives it (lerobot-record, -teleoperate, -replay, -rollout):

- connecting sends nothing, and the first goal of any stream is the measured pose;
- every command is checked against the measured pose (`safety.CommandGuard`): shortened to the
  per-step limit, refused beyond the refusal line or outside the workspace box; and every goal streamed
  toward it is held once more to the per-step limit and the box against the measured pose re-read just
  before it is sent, a measured pose that jumps beyond the refusal line stopping the stream;
- data is fresh or the robot stops: a measured pose older than `max_data_age_s` or stamped 0, a camera
  with no new frame within `max_camera_age_s`, an action answering an observation older than
  `action_timeout_periods` periods; the stream itself stops sending the moment the arm's measured
  pose goes stale;
- a stopped robot raises `SafetyError` naming what went wrong, and sends nothing until the next
  command, which is checked afresh and starts again at the measured pose; any other exception inside
  `get_observation` or `send_action` stops the stream the same way before it propagates;
- after `disconnect` (LeRobot's scripts call it on an error and on Ctrl-C) nothing is sent.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from lerobot_dvrk.core.lerobot_compat.robots import (
    DeviceAlreadyConnectedError,
    DeviceNotConnectedError,
    Robot,
    make_cameras_from_configs,
)
from lerobot_dvrk.core.schema import SETPOINT_VALID, VIDEO_HEIGHT, VIDEO_WIDTH
from lerobot_robot_dvrk.config_dvrk import ROBOT_TYPE, DvrkConfig
from lerobot_robot_dvrk.features import (
    ACTION_KEYS,
    ARM1_JOINTS,
    ARM2_JOINTS,
    action_dict,
    action_pose,
    observed_features,
    robot_keys,
)
from lerobot_robot_dvrk.interrupt import SigintStop
from lerobot_robot_dvrk.poses import nearer_sign
from lerobot_robot_dvrk.safety import CommandGuard, CommandRefused, Interrupted, SafetyError, StaleData
from lerobot_robot_dvrk.servo import ServoStream

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class RosCamera:
    """A camera whose frames come on a ROS image topic (counted by LeRobot as one of the robot's cameras)."""

    name: str
    topic: str


class _QuaternionSigns:
    """Keeps a stream of observed quaternions continuous: each takes the sign nearer the previous one;
    the first of a session (or after a pause) takes qw >= 0, as each trial of the dataset starts."""

    def __init__(self) -> None:
        self.previous: np.ndarray | None = None

    def __call__(self, q: np.ndarray, restart: bool) -> np.ndarray:
        first = restart or self.previous is None
        q = (-q if q[3] < 0 else q) if first else nearer_sign(q, self.previous)
        self.previous = q
        return q


class Dvrk(Robot):
    """A dVRK whose arm 2 (`controlled_arm`) follows LeRobot's actions; see the module docstring."""

    config_class = DvrkConfig
    name = ROBOT_TYPE

    def __init__(self, config: DvrkConfig):
        super().__init__(config)
        self.config = config
        self._lerobot_cameras = make_cameras_from_configs(config.cameras)
        self.cameras: dict[str, Any] = {
            **{name: RosCamera(name, topic) for name, topic in config.image_topics.items()},
            **self._lerobot_cameras,
        }
        self._link = None
        self._stream: ServoStream | None = None
        self._sigint: SigintStop | None = None
        self._guard = CommandGuard(config.safety)
        self._seen: dict[str, int | None] = {}
        """Per camera, the header stamp of the frame the last observation read."""
        self._roles: dict[str, str] = {}
        self._signs = {role: _QuaternionSigns() for role in ("measured2", "measured1")}
        self._last_observation_t: float | None = None
        self.last_observation_info: dict[str, Any] = {}
        """Per observation, for benchmarks: when it was taken and the header stamp (ns) of every stream."""

    # -- LeRobot's interface ------------------------------------------------------------------------

    @property
    def observation_features(self) -> dict:
        floats = {
            key: float
            for feature in observed_features(self.config.read_joints)
            for key in robot_keys(feature)
        }
        frames = {camera: (VIDEO_HEIGHT, VIDEO_WIDTH, 3) for camera in self.config.camera_names}
        return {**floats, **frames}

    @property
    def action_features(self) -> dict:
        return dict.fromkeys(ACTION_KEYS, float)

    @property
    def is_connected(self) -> bool:
        return self._link is not None

    @property
    def is_calibrated(self) -> bool:
        return True  # the dVRK console calibrates and homes the arms

    def calibrate(self) -> None:
        """Nothing to do here: powering, homing and calibration stay with the dVRK console."""

    def configure(self) -> None:
        """Nothing to configure: the robot only reads topics and sends `servo_cp`."""

    def connect(self, calibrate: bool = True) -> None:
        """Subscribe to every topic and wait for their first messages; send nothing."""
        if self.is_connected:
            raise DeviceAlreadyConnectedError(f"{self} is already connected")
        from lerobot_robot_dvrk.ros import require_ros

        require_ros()
        from lerobot_robot_dvrk.ros.robot_link import RobotLink, stream_names

        link = RobotLink(self.config)
        try:
            missing = link.reader.missing(self.config.connect_timeout_s)
            if missing:
                raise ConnectionError(
                    f"no message within {self.config.connect_timeout_s:g} s on {', '.join(missing)}: is the "
                    f"dVRK console (or `lerobot-dvrk sim`) running on ROS domain {link.session.domain_id}?"
                )
            self._roles = stream_names(self.config)
            measured = link.streams[self._roles["measured2"]].fresh(self.config.safety.max_data_age_s)
            try:
                self._guard.check_inside(
                    "the measured pose of " + self.config.controlled_arm, measured.value[:3]
                )
            except CommandRefused as err:
                raise ConnectionError(
                    f"{err}; set --robot.safety.workspace_min / workspace_max for this set-up"
                ) from None
            for camera in self._lerobot_cameras.values():
                camera.connect()
        except BaseException:
            link.close()
            raise
        self._link = link
        self._seen = dict.fromkeys(self.config.camera_names)
        rate = self.config.servo_rate_hz or None
        self._stream = ServoStream(
            publish=link.publish_servo,
            rate_hz=rate,
            segment_s=self.config.segment_fraction * self.config.period_s,
            continue_s=self.config.safety.action_timeout_periods * self.config.period_s,
            continue_m=self.config.safety.refuse_step_m,
            check=self._check_measured,
            stamp_clock=link.session.now_ns,
        )
        self._sigint = SigintStop(self._stream.interrupt).install()
        self._guard.forget()
        self._last_observation_t = None
        logger.info("%s connected on ROS domain %d; nothing sent yet", self, link.session.domain_id)

    def get_observation(self) -> dict[str, Any]:
        """The latest data of every topic, after a new frame of every camera; raises SafetyError (and
        stops commanding) when anything is stale."""
        link = self._require_link()
        try:
            self._raise_pending_fault()
            observation: dict[str, Any] = {}
            stamps: dict[str, int] = {}
            for camera in self.config.camera_names:
                observation[camera], stamps[camera] = self._read_camera(camera)
            now = time.monotonic()
            limit = self.config.safety.max_data_age_s
            samples = {role: link.streams[name].fresh(limit) for role, name in self._roles.items()}
        except BaseException:
            self._stop()
            raise
        stamps.update({role: sample.stamp_ns for role, sample in samples.items()})
        valid = self._stream.commanding(now)
        restart = not valid
        state = self._pose(samples["measured2"].value, self._signs["measured2"], restart)
        arm1 = self._pose(samples["measured1"].value, self._signs["measured1"], restart)
        setpoint2 = self._aligned(samples["setpoint2"].value, state) if valid else state
        setpoint1 = self._aligned(samples["setpoint1"].value, arm1) if valid else arm1
        values = {
            "observation.state": state,
            "observation.arm2.setpoint": setpoint2,
            SETPOINT_VALID: np.array([1.0 if valid else 0.0]),
            "observation.arm1.pose": arm1,
            "observation.arm1.setpoint": setpoint1,
        }
        if self.config.read_joints:
            values[ARM1_JOINTS] = self._joints(samples["joints1"].value)
            values[ARM2_JOINTS] = self._joints(samples["joints2"].value)
        for feature, vector in values.items():
            observation.update(zip(robot_keys(feature), (float(v) for v in vector), strict=True))
        self._last_observation_t = now
        self.last_observation_info = {"t": now, "stamps_ns": stamps, "setpoint_valid": valid}
        return observation

    def send_action(self, action: dict[str, Any]) -> dict[str, Any]:
        """Check `action` (arm 2's pose for the next period) against the measured pose and stream it;
        returns the pose sent. Raises SafetyError, sending nothing, when a limit refuses it."""
        link = self._require_link()
        try:
            try:
                requested = action_pose(action)
            except ValueError as err:
                raise CommandRefused(f"{err}: nothing sent") from None
            self._raise_pending_fault()
            now = time.monotonic()
            timeout = self.config.safety.action_timeout_periods * self.config.period_s
            if self._last_observation_t is None:
                raise CommandRefused("an action before any observation: nothing sent")
            age = now - self._last_observation_t
            if age > timeout:
                raise StaleData(
                    f"no new action within {timeout:.3f} s of the observation (this one came after "
                    f"{age:.3f} s): stopped commanding"
                )
            measured = link.streams[self._roles["measured2"]].fresh(self.config.safety.max_data_age_s).value
            checked = self._guard.check(requested, measured)
            self._stream.command(checked.pose, measured)
        except BaseException:
            self._stop()
            raise
        if checked.shortened:
            logger.debug("command shortened to the per-step limit (%.4f mm)", checked.step_m * 1e3)
        return action_dict(checked.pose)

    def disconnect(self) -> None:
        """Stop the stream (nothing is sent after this), then close the node and cameras."""
        if not self.is_connected:
            raise DeviceNotConnectedError(f"{self} is not connected")
        link, self._link = self._link, None
        try:
            self._stream.close()
            self._sigint.restore()
        finally:
            try:
                for camera in self._lerobot_cameras.values():
                    if camera.is_connected:
                        camera.disconnect()
            finally:
                link.close()
        logger.info("%s disconnected", self)

    # -- internals ----------------------------------------------------------------------------------

    def _require_link(self):
        if self._link is None:
            raise DeviceNotConnectedError(f"{self} is not connected")
        return self._link

    def _check_measured(self, goal: np.ndarray, first: bool) -> np.ndarray:
        """The stream's check before every goal: the controlled arm's measured pose, read now, is fresh,
        and the goal is held to the limits against it (`CommandGuard.limit_goal`)."""
        link = self._link
        if link is None:
            raise DeviceNotConnectedError("disconnected")
        measured = link.streams[self._roles["measured2"]].fresh(self.config.safety.max_data_age_s).value
        return self._guard.limit_goal(goal, measured, first)

    def _raise_pending_fault(self) -> None:
        if self._stream.interrupted:
            if self._sigint.take_owed():
                raise KeyboardInterrupt("Ctrl-C (SIGINT): the robot stopped commanding")
            raise Interrupted("Ctrl-C (SIGINT): stopped commanding; nothing is sent until reconnected")
        fault = self._stream.fault
        if fault is not None:
            self._stream.clear_fault()
            self._stop()
            if isinstance(fault, SafetyError):
                raise type(fault)(str(fault)) from fault
            raise StaleData(f"the servo stream failed ({type(fault).__name__}: {fault}): stopped commanding")

    def _stop(self) -> None:
        if self._stream is not None:
            self._stream.halt()
        self._guard.forget()

    def _read_camera(self, camera: str) -> tuple[np.ndarray, int]:
        from lerobot_robot_dvrk.ros.messages import frame_of

        limit = self.config.safety.max_camera_age_s
        if camera in self._lerobot_cameras:
            frame = self._lerobot_cameras[camera].async_read(timeout_ms=limit * 1000)
            if frame.shape[:2] != (VIDEO_HEIGHT, VIDEO_WIDTH):
                import cv2

                frame = cv2.resize(frame, (VIDEO_WIDTH, VIDEO_HEIGHT), interpolation=cv2.INTER_AREA)
            return frame, 0
        from lerobot_robot_dvrk.ros.robot_link import camera_stream_name

        sample = self._link.streams[camera_stream_name(camera)].wait_new_stamp(self._seen[camera], limit)
        self._seen[camera] = sample.stamp_ns
        return frame_of(sample.value), sample.stamp_ns

    @staticmethod
    def _pose(pose: np.ndarray, signs: _QuaternionSigns, restart: bool) -> np.ndarray:
        q = pose[3:] / np.linalg.norm(pose[3:])
        return np.concatenate([pose[:3], signs(q, restart)])

    @staticmethod
    def _aligned(pose: np.ndarray, reference: np.ndarray) -> np.ndarray:
        q = pose[3:] / np.linalg.norm(pose[3:])
        return np.concatenate([pose[:3], nearer_sign(q, reference[3:])])

    @staticmethod
    def _joints(positions: np.ndarray) -> np.ndarray:
        out = np.zeros(6)
        out[: min(6, len(positions))] = positions[:6]
        return out
