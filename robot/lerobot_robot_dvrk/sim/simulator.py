"""The simulated dVRK's state, tick by tick, without ROS: what each arm and camera shows.

- Arm 1 (PSM1) replays its recording: measured pose c, setpoint e of the sample before (c at the first
  sample), joints a, of the sample to come once the robot has answered the one shown (`timeline`).
- Arm 2 (PSM2) answers each command it receives (`arm_model.FollowModel`), once the command's goals
  have all come in (a state tick without a goal of it, or the next command); its setpoint is the last
  goal, shortened to `cap_m` from the measured position when farther (the teleoperation's cap of the
  recorded trials; counted in `capped`), its joints replay b (the sim has no kinematics).
- Every goal is also judged as it arrives, before any of that (`Receipt`): a goal farther than `cap_m`
  from the arm's pose at receipt AND from every pose the arm left within the last `GRACE_GOALS` goals
  (a robot may not have received the arm's latest move when it sent the goal) counts as beyond the cap
  (`beyond_cap`).
- Faults move the arm as a real one may be moved: `jump` (bumped by some distance) and `lag` (follows
  with a smaller gain).
- The MTM replays arm 2's recorded commands f, one sample ahead once the robot has answered (`timeline`).
- The cameras replay the trial's frames, a sample at a time, in step with the robot (`timeline`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from lerobot_robot_dvrk.poses import as_pose, nearer_sign
from lerobot_robot_dvrk.sim.arm_model import FollowModel
from lerobot_robot_dvrk.sim.timeline import Timeline
from lerobot_robot_dvrk.sim.trial import SimTrial

STATE_RATE_HZ = 100
"""The dVRK publishes its arms' state every 10 ms."""
GRACE_GOALS = 25
"""A pose the arm left counts, for the cap, for this many goals after (50 ms of a 500 Hz stream): the
measured pose a goal was held to may not reflect the arm's latest move yet."""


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


@dataclass(frozen=True)
class Receipt:
    """A goal as arm 2 received it, before the sim normalises or caps it, and the arm it found."""

    goal: np.ndarray
    arm: np.ndarray
    """Arm 2's measured pose when the goal arrived."""
    arm_recent: tuple[np.ndarray, ...]
    """The poses arm 2 left within the last GRACE_GOALS goals, latest first."""
    distance_m: float
    """The goal's distance from the nearest of those."""
    beyond_cap: bool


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
        self.fitted_gain = self.model.gain
        self.measured2 = trial.arm2[0].copy()
        self._left: list[tuple[np.ndarray, int]] = []
        """The poses arm 2 left, with the goal count when it left each, latest first."""
        self.setpoint2 = trial.arm2[0].copy()
        self.tick_index = 0
        self._command_stamp: int | None = None
        self._command_sample: int | None = None
        self._answer_due = False
        self._last_goal_t = 0.0
        self.commands = 0
        self.capped = 0
        self.beyond_cap = 0
        self.last_receipt: Receipt | None = None

    def receive(self, pose) -> Receipt:
        """Judge a goal as it arrives, against the arm's pose now and before its latest move."""
        goal = as_pose(pose)
        self._left = [(arm, count) for arm, count in self._left if self.commands - count < GRACE_GOALS]
        recent = tuple(arm.copy() for arm, _ in self._left)
        distance = min(float(np.linalg.norm(goal[:3] - arm[:3])) for arm in (self.measured2, *recent))
        beyond = self.cap_m is not None and distance > self.cap_m
        self.beyond_cap += int(beyond)
        return Receipt(goal, self.measured2.copy(), recent, distance, beyond)

    def jump(self, distance_m: float) -> None:
        """Arm 2 bumped: its measured pose moves `distance_m` along x at once."""
        moved = self.measured2.copy()
        moved[0] += distance_m
        self._move(moved)

    def lag(self, gain: float | None) -> None:
        """Arm 2 follows with `gain` a period from now on (None: the trial's fitted gain again)."""
        self.model = replace(self.model, gain=self.fitted_gain if gain is None else float(gain))

    def _move(self, pose: np.ndarray) -> None:
        self._left.insert(0, (self.measured2, self.commands))
        self.measured2 = pose

    def command(self, pose, now: float, stamp_ns: int) -> bool:
        """A `servo_cp` goal for arm 2 arrived; returns whether it started an episode."""
        self.last_receipt = self.receive(pose)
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
            self._move(self.model.answer(self.measured2, self.setpoint2, self._command_sample))
            self._answer_due = False

    def tick(self, now: float) -> Snapshot:
        """Advance one state tick; returns what to publish now."""
        camera_tick = self.tick_index % self.substeps == 0
        if self._answer_due and now - self._last_goal_t >= 1.0 / STATE_RATE_HZ:
            self._answer()
        events = tuple(self.timeline.tick(now))
        if "rewound" in events:
            self._move(self.trial.arm2[0].copy())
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
