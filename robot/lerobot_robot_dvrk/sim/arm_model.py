"""How the simulated arm 2 answers a command: as the recorded trial shows the real one did.

In the recordings arm 2's measured position moves, over the period after each command, a fairly
constant part `gain` of the way from where it is to the command (fitted by least squares on the
trial; docs/robot.md gives the range over the public trials), and the rest of its motion is a
disturbance (the tissue, the controller) that the command does not explain. The model replays that
disturbance as recorded: fed the trial's own commands it gives back the recorded poses, and fed
anything else it answers them the way the arm did. The orientation follows the same rule (slerp by the
gain, then the recorded residual rotation).

The relation is per command, as the data has it (one command, the pose a period later), whatever
stream of goals the robot sends to reach that command: the sim applies it once each command's goals
have all come in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from lerobot_robot_dvrk.poses import nearer_sign, slerp

MIN_GAIN = 0.05


@dataclass(frozen=True)
class FollowModel:
    gain: float
    """Part of the way to a command the measured position covers in one period."""
    residual_position: np.ndarray
    """(N - 1, 3): per sample, the recorded motion the gain does not explain (m)."""
    residual_rotation: np.ndarray
    """(N - 1, 3): per sample, the recorded rotation the gain does not explain (rotation vector)."""

    @classmethod
    def fit(cls, states: np.ndarray, commands: np.ndarray) -> FollowModel:
        """Fit to a trial's measured poses `states` (N, 7) and commands for t+1 `commands` (N, 7)."""
        states = np.asarray(states, dtype=np.float64)
        commands = np.asarray(commands, dtype=np.float64)
        lead = commands[:-1, :3] - states[:-1, :3]
        moved = states[1:, :3] - states[:-1, :3]
        denominator = float(np.sum(lead * lead))
        gain = float(np.sum(lead * moved) / denominator) if denominator > 0 else 1.0
        gain = float(np.clip(gain, MIN_GAIN, 1.0))
        residual_position = moved - gain * lead
        rotations = []
        for t in range(len(states) - 1):
            q_sp = nearer_sign(commands[t, 3:], states[t, 3:])
            predicted = Rotation.from_quat(slerp(states[t, 3:], q_sp, gain))
            rotations.append((Rotation.from_quat(states[t + 1, 3:]) * predicted.inv()).as_rotvec())
        residual_rotation = np.array(rotations).reshape(-1, 3)
        return cls(gain, residual_position, residual_rotation)

    def answer(self, measured: np.ndarray, command: np.ndarray, sample: int | None) -> np.ndarray:
        """The measured pose a period after `command`, from `measured`; while the trial plays sample
        `sample`, plus that sample's recorded disturbance (None: the trial is not playing, none)."""
        position = measured[:3] + self.gain * (command[:3] - measured[:3])
        q = slerp(measured[3:], nearer_sign(command[3:], measured[3:]), self.gain)
        if sample is not None and 0 <= sample < len(self.residual_position):
            position = position + self.residual_position[sample]
            q = (Rotation.from_rotvec(self.residual_rotation[sample]) * Rotation.from_quat(q)).as_quat()
            q = nearer_sign(q, measured[3:])
        return np.concatenate([position, q / np.linalg.norm(q)])
