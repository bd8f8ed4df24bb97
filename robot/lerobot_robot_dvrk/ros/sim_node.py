"""The simulated dVRK on ROS 2: the CRTK topics of PSM1, PSM2 and MTMR and six camera topics, served
from a converted trial (`sim.simulator`), on the same names a dVRK 2.x console uses.

Published every 10 ms: `/<arm>/measured_cp`, `/<arm>/setpoint_cp` for PSM1, PSM2 and MTMR,
`/<arm>/measured_js` for the two PSMs; every 40 ms the six frames (`sensor_msgs/Image`, rgb8). Read:
`/PSM2/servo_cp`; a `servo_cp` to any other arm is logged as a violation and ignored.

Faults to try the robot's watchdog with, as `std_msgs/String` on `/dvrk_sim/fault`:
`freeze <stream>` (stop publishing it), `zero_stamp <stream>` (stamp 0: CRTK's invalid data),
`repeat_stamp <stream>` (re-publish with a frozen stamp), `drop <stream> <seconds>` (stop publishing it
for that long, then resume), `jump <arm> <mm>` (the controlled arm's measured pose moves that far along
x at once: bumped), `lag <arm> <gain>` (it follows each command by that part of the way instead of the
trial's gain), `clear` (every fault ended, the fitted gain back). A stream is named like
`PSM2/measured_cp` or `camera p1_left`. The operator, for the teleoperator: `move <mtm> <dx> <dy>
<dz>` (the MTM's pose shifted by that many mm from what it replays), `clutch on` / `clutch off` (the
console's clutch pedal, `sensor_msgs/Joy` on `/console/clutch`, published every tick once set); `clear`
ends them too.

`--log FILE` writes one JSON line per event (each goal received, each camera frame, each change of
state), with `time.monotonic()` times: the benchmark's and the tests' record of what the arm was sent.
A goal's line holds it as received (`pose`, before the sim normalises or caps it), arm 2's measured pose
at that moment (`arm`) and the poses it left within the last few goals (`arm_recent`, see
`sim.simulator.GRACE_GOALS`), whether it was beyond the cap, and the receipt times (`t`, `received_ns`).
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import IO

import numpy as np
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import Image, JointState, Joy
from std_msgs.msg import String

from lerobot_dvrk.core.schema import JOINT_NAMES
from lerobot_robot_dvrk.crtk import arm_topic, default_image_topics
from lerobot_robot_dvrk.ros.messages import (
    POSE_TYPES,
    image_message,
    joint_message,
    pose_message,
    pose_of,
    set_stamp,
)
from lerobot_robot_dvrk.ros.messages import stamp_ns as message_stamp_ns
from lerobot_robot_dvrk.ros.session import RosSession
from lerobot_robot_dvrk.ros.topics import IMAGE_QOS_DEPTH, KINEMATICS_QOS_DEPTH, qos
from lerobot_robot_dvrk.sim.simulator import STATE_RATE_HZ, Simulator

FAULT_TOPIC = "/dvrk_sim/fault"
CLUTCH_TOPIC = "/console/clutch"
IMAGE_SPACING_S = 0.001
"""Between two camera frames of one tick."""
FAULTS = ("freeze", "zero_stamp", "repeat_stamp", "drop")
ARM_FAULTS = ("jump", "lag")
SERVO_QOS_DEPTH = 1000
"""Goals held for a callback that falls behind (2 s at 500 Hz): the log keeps every goal received."""


class SimNode:
    """Publishes a Simulator's state on ROS at its state rate, from a thread of its own, until `close`."""

    def __init__(
        self,
        simulator: Simulator,
        domain_id: int | None = None,
        controlled_arm: str = "PSM2",
        observed_arm: str = "PSM1",
        master: str = "MTMR",
        namespace: str = "",
        pose_message_type: str = "PoseStamped",
        cameras: bool = True,
        log_path: Path | None = None,
    ):
        self.sim = simulator
        self.arms = {"controlled": controlled_arm, "observed": observed_arm, "master": master}
        self.pose_type = pose_message_type
        self.session = RosSession("dvrk_sim", domain_id)
        self._lock = threading.Lock()
        self._publishing = threading.Lock()
        self._faults: dict[str, tuple[str, int, float]] = {}
        """Stream -> (fault, when it began (ns), when it ends (monotonic s; inf: until cleared))."""
        self._log: IO[str] | None = log_path.open("a", buffering=1) if log_path else None
        self.violations = 0
        self._frame_stamp_ns = 0
        self._mtm_offset = np.zeros(3)
        self._clutch: bool | None = None
        node = self.session.node
        kinematics_qos = qos(KINEMATICS_QOS_DEPTH)
        self._pose_pubs = {}
        for arm in self.arms.values():
            for command in ("measured_cp", "setpoint_cp"):
                name = f"{arm}/{command}"
                self._pose_pubs[name] = node.create_publisher(
                    POSE_TYPES[pose_message_type], arm_topic(namespace, arm, command), kinematics_qos
                )
        self._joint_pubs = {
            f"{arm}/measured_js": node.create_publisher(
                JointState, arm_topic(namespace, arm, "measured_js"), kinematics_qos
            )
            for arm in (observed_arm, controlled_arm)
        }
        self._clutch_pub = node.create_publisher(Joy, CLUTCH_TOPIC, kinematics_qos)
        self._image_pubs = {}
        if cameras:
            for camera, topic in default_image_topics().items():
                if camera in simulator.trial.frames:
                    self._image_pubs[f"camera {camera}"] = (
                        camera,
                        node.create_publisher(Image, topic, qos(IMAGE_QOS_DEPTH)),
                    )
        self._subscriptions = [
            node.create_subscription(
                PoseStamped, arm_topic(namespace, arm, "servo_cp"), self._servo(arm), qos(SERVO_QOS_DEPTH)
            )
            for arm in self.arms.values()
        ]
        self._subscriptions.append(node.create_subscription(String, FAULT_TOPIC, self._fault, 10))
        self._running = True
        self._thread = threading.Thread(target=self._run, name="dvrk-sim", daemon=True)
        self._write({"event": "start", "samples": len(simulator.trial), "trial": simulator.trial.trial})
        self._thread.start()

    @property
    def domain_id(self) -> int:
        return self.session.domain_id

    def _servo(self, arm: str):
        def receive(message: PoseStamped) -> None:
            now = time.monotonic()
            received_ns = time.time_ns()
            pose = pose_of(message)
            if arm != self.arms["controlled"]:
                self.violations += 1
                self._write({"event": "violation", "t": now, "arm": arm, "pose": pose.tolist()})
                return
            stamp = message_stamp_ns(message.header)
            with self._lock:
                started = self.sim.command(pose, now, stamp)
                receipt = self.sim.last_receipt
                sample = self.sim.timeline.sample
            if started:
                self._write({"event": "started", "t": now, "sample": sample})
            self._write(
                {
                    "event": "servo_cp",
                    "t": now,
                    "stamp_ns": stamp,
                    "received_ns": received_ns,
                    "pose": pose.tolist(),
                    "arm": receipt.arm.tolist(),
                    "arm_recent": [arm.tolist() for arm in receipt.arm_recent],
                    "beyond_cap": receipt.beyond_cap,
                    "sample": sample,
                }
            )

        return receive

    def _fault(self, message: String) -> None:
        words = message.data.split()
        kind, rest = (words[0], words[1:]) if words else ("", [])
        now = time.monotonic()
        with self._lock:
            if kind == "clear":
                self._faults.clear()
                self.sim.lag(None)
                self._mtm_offset, self._clutch = np.zeros(3), None
            elif kind == "move" and len(rest) == 4 and rest[0] == self.arms["master"]:
                self._mtm_offset = self._mtm_offset + np.array([float(v) for v in rest[1:]]) / 1000.0
            elif kind == "clutch" and rest in (["on"], ["off"]):
                self._clutch = rest == ["on"]
            elif kind in ARM_FAULTS and len(rest) == 2 and rest[0] == self.arms["controlled"]:
                if kind == "jump":
                    self.sim.jump(float(rest[1]) / 1000.0)
                else:
                    self.sim.lag(float(rest[1]))
            elif kind == "drop" and len(rest) >= 2:
                until = now + float(rest[-1])
                self._faults[" ".join(rest[:-1])] = (kind, self.session.now_ns(), until)
            elif kind in FAULTS and rest:
                self._faults[" ".join(rest)] = (kind, self.session.now_ns(), float("inf"))
            else:
                self._write({"event": "fault ignored", "t": now, "fault": message.data})
                return
        self._write({"event": "fault", "t": now, "fault": message.data})

    def _run(self) -> None:
        period = 1.0 / STATE_RATE_HZ
        next_t = time.monotonic()
        while self._running:
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            now = time.monotonic()
            next_t += period
            if now - next_t > 5 * period:  # far behind (a stalled machine): keep the rate, drop the backlog
                next_t = now + period
            # One tick's state goes out whole, MTM first, then the frames: a robot that has a frame has
            # the MTM pose of its sample (the sim shows a sample a tick after the MTM moved to it).
            with self._publishing:
                with self._lock:
                    shot = self.sim.tick(now)
                    for name in [n for n, (_, _, until) in self._faults.items() if now >= until]:
                        del self._faults[name]
                    faults = dict(self._faults)
                if not self._running:
                    return
                self._publish(shot, faults, now)

    def _publish(self, shot, faults, now: float) -> None:
        now_ns = self.session.now_ns()
        stamp = {name: self._stamp_with(faults, name, now_ns) for name in self._all_streams()}
        arms = self.arms
        mtm = np.concatenate([shot.mtm[:3] + self._mtm_offset, shot.mtm[3:]])
        poses = {
            f"{arms['master']}/measured_cp": mtm,
            f"{arms['master']}/setpoint_cp": mtm,
            f"{arms['controlled']}/measured_cp": shot.measured2,
            f"{arms['controlled']}/setpoint_cp": shot.setpoint2,
            f"{arms['observed']}/measured_cp": shot.measured1,
            f"{arms['observed']}/setpoint_cp": shot.setpoint1,
        }
        for name, pose in poses.items():
            if stamp[name] is not None:
                self._pose_pubs[name].publish(pose_message(pose, stamp[name], kind=self.pose_type))
        for name, joints in (
            (f"{arms['observed']}/measured_js", shot.joints1),
            (f"{arms['controlled']}/measured_js", shot.joints2),
        ):
            if stamp[name] is not None:
                self._joint_pubs[name].publish(joint_message(joints, stamp[name], JOINT_NAMES))
        if self._clutch is not None:
            pedal = Joy(buttons=[int(self._clutch)])
            set_stamp(pedal.header, now_ns)
            self._clutch_pub.publish(pedal)
        for event in shot.events:
            if event != "advanced":
                self._write({"event": event, "t": now, "sample": shot.sample})
        if (shot.camera_tick or shot.new_frame) and self._image_pubs:
            if shot.new_frame:
                self._frame_stamp_ns = now_ns
            for name, (camera, publisher) in self._image_pubs.items():
                frame_stamp = self._frame_stamp_ns if name not in faults else stamp[name]
                if frame_stamp is not None:
                    publisher.publish(image_message(self.sim.trial.frames[camera][shot.sample], frame_stamp))
                    # Six frames sent back to back overrun the loopback transport (the first ones then
                    # come late, sent again); cameras of their own never send in step like that.
                    time.sleep(IMAGE_SPACING_S)
            if shot.new_frame:
                self._write({"event": "frame", "t": now, "stamp_ns": now_ns, "sample": shot.sample})

    def _stamp_with(self, faults, name: str, now_ns: int) -> int | None:
        fault = faults.get(name)
        if fault is None:
            return now_ns
        kind, since_ns, _ = fault
        return None if kind in ("freeze", "drop") else 0 if kind == "zero_stamp" else since_ns

    def _all_streams(self) -> list[str]:
        return [*self._pose_pubs, *self._joint_pubs, *self._image_pubs]

    def _write(self, record: dict) -> None:
        if self._log is not None:
            self._log.write(json.dumps(record) + "\n")

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=2.0)
        self._write(
            {
                "event": "stop",
                "t": time.monotonic(),
                "commands": self.sim.commands,
                "capped": self.sim.capped,
                "beyond_cap": self.sim.beyond_cap,
                "violations": self.violations,
                "episodes": self.sim.timeline.episodes_started,
            }
        )
        self.session.close()
        if self._log is not None:
            self._log.close()
