"""One converted trial served in closed loop, in process: arm 2 follows what it is commanded, the rest
replays the recording.

Arm 2 is stepped by the simulated dVRK of `lerobot-dvrk sim` itself (`lerobot_robot_dvrk.sim`: the
trial's fitted follow model with its recorded disturbance, the teleoperation's cap on the setpoint,
the timeline that shows sample t+1 once sample t's command is in), driven on a clock of its own instead
of ROS time, and every command first passes the `dvrk` robot's own guard (`lerobot_robot_dvrk.safety`,
default limits unless given). Arm 1, the joints, the calibration and the cameras replay the trial.

The observation at sample t is what the `dvrk` robot hands a policy, under the dataset's feature names:
arm 2's measured pose and setpoint from the sim (the setpoint is the measured pose, and the flag 0,
before the first command and after a refused one, as the robot reports while it is not commanding),
every other `observation.*` vector as recorded at t.

A refused command sends nothing: the arm keeps servoing to its last goal, as a dVRK holds it, and the
next command is checked afresh (the robot's guard forgets its quaternion sign).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.linalg import norm

from lerobot_dvrk.core.schema import FPS, SETPOINT, SETPOINT_VALID, STATE
from lerobot_dvrk.evaluation.replay_data import ReplayEpisode
from lerobot_robot_dvrk.features import ARM1_JOINTS, ARM2_JOINTS
from lerobot_robot_dvrk.poses import nearer_sign, rotation_angle
from lerobot_robot_dvrk.safety import CommandGuard, CommandRefused, DvrkSafetyConfig
from lerobot_robot_dvrk.sim.simulator import Simulator
from lerobot_robot_dvrk.sim.trial import SimTrial

PERIOD_S = 1.0 / FPS
ANSWER_AFTER_S = PERIOD_S / 2
"""When, after a command, the sim's clock ticks: past its quiet time, so arm 2 answers and the next
sample is shown (lerobot_robot_dvrk.sim.timeline)."""
OBSERVATION_PREFIX = "observation."
SHORTENED_M = 1e-6
SHORTENED_DEG = 1e-4
"""A command counts as shortened when the guard moved it by more than these: the recorded commands lie
on the 0.2 mm limit itself, and rounding puts some of them a hair beyond it."""


@dataclass(frozen=True)
class StepOutcome:
    """What became of one command."""

    sent: np.ndarray | None
    """The pose sent to the arm (after the guard), None when refused."""
    shortened: bool
    """Whether the guard moved it by more than SHORTENED_M (to its per-step limit)."""
    refused: str | None
    """The guard's reason when it refused the command."""


def sim_trial(episode: ReplayEpisode) -> SimTrial:
    """The sim's view of a converted episode: arm 2's poses and commands, arm 1, the joints (no frames:
    the cameras are served from the episode itself)."""
    n = len(episode)

    def vectors(key: str, width: int) -> np.ndarray:
        value = episode.vectors.get(key)
        return np.zeros((n, width)) if value is None else value.astype(np.float64).reshape(n, width)

    arm1 = vectors("observation.arm1.pose", 7)
    return SimTrial(
        trial=episode.trial,
        episode_index=episode.episode_index,
        arm2=episode.states,
        arm2_command=episode.commands,
        arm1=arm1,
        arm1_command=arm1,
        joints1=vectors(ARM1_JOINTS, 6),
        joints2=vectors(ARM2_JOINTS, 6),
        frames={},
    )


class ClosedLoopTrial:
    """Arm 2 of one trial in closed loop; `observation()` then `step(command)`, `len(self)` times."""

    def __init__(self, episode: ReplayEpisode, safety: DvrkSafetyConfig | None = None):
        self.episode = episode
        self.safety = safety or DvrkSafetyConfig()
        self.vector_keys = [k for k in episode.vectors if k.startswith(OBSERVATION_PREFIX)]
        self._trial = sim_trial(episode)
        self.reset()

    def __len__(self) -> int:
        return len(self.episode)

    def reset(self) -> None:
        self.sim = Simulator(self._trial, FPS)
        self.guard = CommandGuard(self.safety)
        self.t = 0
        self.commanding = False

    @property
    def done(self) -> bool:
        return self.t >= len(self)

    @property
    def measured(self) -> np.ndarray:
        """Arm 2's measured pose now (float64)."""
        return self.sim.measured2.copy()

    def observation(self) -> dict[str, np.ndarray]:
        """Every `observation.*` vector of sample t (float32), arm 2's from the sim."""
        t = min(self.t, len(self) - 1)
        values = {k: self.episode.vectors[k][t] for k in self.vector_keys}
        state = self.sim.measured2
        setpoint = self.sim.setpoint2 if self.commanding else state
        setpoint = np.concatenate([setpoint[:3], nearer_sign(setpoint[3:], state[3:])])
        values[STATE] = state.astype(np.float32)
        if SETPOINT in values:
            values[SETPOINT] = setpoint.astype(np.float32)
        if SETPOINT_VALID in values:
            values[SETPOINT_VALID] = np.array([1.0 if self.commanding else 0.0], dtype=np.float32)
        return values

    def step(self, command: np.ndarray) -> StepOutcome:
        """Check `command` (arm 2's pose for t+1) with the robot's guard, send it, let the sim answer
        and show sample t+1."""
        if self.done:
            raise RuntimeError(f"trial {self.episode.trial}: all {len(self)} samples already stepped")
        now = self.t * PERIOD_S
        requested = np.asarray(command, dtype=np.float64).reshape(7)
        try:
            checked = self.guard.check(requested, self.sim.measured2)
        except CommandRefused as refusal:
            self.guard.forget()
            self.sim.command(self.sim.setpoint2, now, stamp_ns=self.t + 1)  # the arm holds its last goal
            outcome = StepOutcome(None, False, str(refusal))
            self.commanding = False
        else:
            self.sim.command(checked.pose, now, stamp_ns=self.t + 1)
            moved_m = float(np.linalg.norm(checked.pose[:3] - requested[:3]))
            unit = requested[3:] / norm(requested[3:])
            turned_deg = float(np.degrees(rotation_angle(checked.pose[3:], unit)))
            shortened = checked.shortened and (moved_m > SHORTENED_M or turned_deg > SHORTENED_DEG)
            outcome = StepOutcome(checked.pose.copy(), shortened, None)
            self.commanding = True
        events = self.sim.tick(now + ANSWER_AFTER_S).events
        if not ({"advanced", "ended"} & set(events)):
            raise RuntimeError(f"trial {self.episode.trial}: the sim did not move on at sample {self.t}")
        self.t += 1
        return outcome
