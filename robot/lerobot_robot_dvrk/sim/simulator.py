"""The simulated dVRK's state, tick by tick, without ROS: what each arm and camera shows.

- Arm 1 (PSM1) replays its recording: measured pose c, setpoint e of the sample before (c at the first
  sample), joints a, of the sample to come once the robot has answered the one shown (`timeline`).
- Arm 2 (PSM2) answers each command it receives (`arm_model.FollowModel`), once the command's goals
  have all come in (a state tick without a goal of it, or the next command); its setpoint is the last
  goal, shortened to `cap_m` from the measured position when farther (the teleoperation's cap of the
  recorded trials; counted in `capped`), its joints replay b (the sim has no kinematics).
- The MTM replays arm 2's recorded commands f, one sample ahead once the robot has answered (`timeline`).
- The cameras replay the trial's frames, a sample at a time, in step with the robot (`timeline`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_robot_dvrk.poses import as_pose, nearer_sign
from lerobot_robot_dvrk.sim.arm_model import FollowModel
from lerobot_robot_dvrk.sim.timeline import Timeline
from lerobot_robot_dvrk.sim.trial import SimTrial

STATE_RATE_HZ = 100
"""The dVRK publishes its arms' state every 10 ms."""


@dataclass(frozen=True)
class Snapshot:
    """Everything the sim publishes at one tick."""

    camera_tick: bool
    """A tick of the cameras' 25 Hz clock: the frame shown is sent again (new while the scene is still)."""
    new_frame: bool
    """Whether the frame shown is new at this tick (a sample just shown, or a still scene's tick)."""
    sample: int
    mtm_sample: int
    measured2: np.ndarray
    setpoint2: np.ndarray
    measured1: np.ndarray
    setpoint1: np.ndarray
    mtm: np.ndarray
    joints1: np.ndarray
    joints2: np.ndarray
    events: tuple[str, ...]


class Simulator:
    def __init__(
        self,
        trial: SimTrial,
        fps: int,
        restart_after_s: float = 0.25,
        cap_m: float | None = 2e-4,
    ):
        if STATE_RATE_HZ % fps:
            raise ValueError(f"the sim's state rate {STATE_RATE_HZ} Hz must be a multiple of fps {fps}")
        self.trial = trial
        self.substeps = STATE_RATE_HZ // fps
        self.model = FollowModel.fit(trial.arm2, trial.arm2_command)
        self.timeline = Timeline(len(trial), restart_after_s=restart_after_s, quiet_s=1.0 / STATE_RATE_HZ)
        self.cap_m = cap_m
        self.measured2 = trial.arm2[0].copy()
        self.setpoint2 = trial.arm2[0].copy()
        self.tick_index = 0
        self._command_stamp: int | None = None
        self._command_sample: int | None = None
        self._answer_due = False
        self._last_goal_t = 0.0
        self.commands = 0
        self.capped = 0

    def command(self, pose, now: float, stamp_ns: int) -> bool:
        """A `servo_cp` goal for arm 2 arrived; returns whether it started an episode."""
        goal = as_pose(pose)
        goal[3:] = nearer_sign(goal[3:] / np.linalg.norm(goal[3:]), self.measured2[3:])
        lead = goal[:3] - self.measured2[:3]
        distance = float(np.linalg.norm(lead))
        if self.cap_m is not None and distance > self.cap_m:
            goal[:3] = self.measured2[:3] + lead * (self.cap_m / distance)
            self.capped += 1
        if stamp_ns != self._command_stamp:  # a new command: the last one is answered first
            self._answer()
            self._command_stamp = stamp_ns
            self._command_sample = self.timeline.playing_sample
        self.setpoint2 = goal
        self._answer_due = True
        self._last_goal_t = now
        self.commands += 1
        started = self.timeline.command(now, stamp_ns)
        if started:
            self._command_sample = self.timeline.sample
        return started

    def _answer(self) -> None:
        """Arm 2 answers the command whose goals have come in (its last goal is its target)."""
        if self._answer_due:
            self.measured2 = self.model.answer(self.measured2, self.setpoint2, self._command_sample)
            self._answer_due = False

    def tick(self, now: float) -> Snapshot:
        """Advance one state tick; returns what to publish now."""
        camera_tick = self.tick_index % self.substeps == 0
        if self._answer_due and now - self._last_goal_t >= 1.0 / STATE_RATE_HZ:
            self._answer()
        events = tuple(self.timeline.tick(now))
        if "rewound" in events:
            self.measured2 = self.trial.arm2[0].copy()
            self.setpoint2 = self.trial.arm2[0].copy()
            self._answer_due = False
        k, trial = self.timeline.sample, self.trial
        ahead = self.timeline.mtm_sample  # kinematics lead the frames (timeline)
        snapshot = Snapshot(
            camera_tick=camera_tick,
            new_frame="advanced" in events or (camera_tick and self.timeline.live_frames),
            sample=k,
            mtm_sample=self.timeline.mtm_sample,
            measured2=self.measured2.copy(),
            setpoint2=self.setpoint2.copy(),
            measured1=trial.arm1[ahead],
            setpoint1=trial.arm1_command[ahead - 1] if ahead > 0 else trial.arm1[0],
            mtm=trial.arm2_command[ahead],
            joints1=trial.joints1[ahead],
            joints2=trial.joints2[ahead],
            events=events,
        )
        self.tick_index += 1
        return snapshot
