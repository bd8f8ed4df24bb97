"""The limits every command to the controlled arm passes, checked against its measured pose.

Each command is a pose target for the next control period. In order:

1. it must be finite, with a quaternion of norm near 1 (then normalised; a linear blend of two
   quaternions, as LeRobot's action interpolation makes, is not unit);
2. its quaternion takes the sign nearer the last one sent (the measured pose's for a first command),
   so that what is sent never flips between q and -q;
3. both the requested and the sent position must lie in the workspace box, else it is refused;
4. its distance from the measured pose is limited per step: up to `max_step_m` (and `max_step_deg`)
   it is sent as it is; beyond, up to `refuse_step_m` (`refuse_step_deg`), it is shortened to the
   limit along the same direction, as the teleoperation of the recorded trials capped each command;
   beyond that it is refused, because no teleoperated or learned step is that large, while a wrong
   frame, unit or stale target is.

A refusal raises CommandRefused and the caller sends nothing. The defaults come from the recorded
trials (docs/robot.md gives the figures and how to change them).

Every goal streamed toward a command is held to the same limits once more, against the measured pose
newest when it is sent (`CommandGuard.limit_goal`): a goal farther than `max_step_m` (`max_step_deg`)
from it is clamped to the limit along the line to the goal, one outside the box stops the stream, and a
measured pose that jumped by more than the refusal line since the previous goal stops it too
(MeasuredJump): the arm was bumped, or its controller faulted.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lerobot_robot_dvrk.poses import as_pose, nearer_sign, rotation_angle, slerp

MM_PER_M = 1000.0


class SafetyError(RuntimeError):
    """The robot stopped commanding the arm; the message says why."""


class CommandRefused(SafetyError):
    """A command the limits refuse: nothing of it was sent."""


class StaleData(SafetyError):
    """Data the robot commands from is too old or invalid: it stopped commanding."""


class Interrupted(SafetyError):
    """Ctrl-C (SIGINT) reached the program: the robot stopped commanding at once."""


class MeasuredJump(SafetyError):
    """The measured pose moved farther than the refusal line between two goals: the stream stopped."""


GOAL_MARGIN = 1e-9
"""A clamped goal lies this fraction inside its limit, so that rounding never puts it past the limit."""


def _default_workspace_min() -> list[float]:
    return [-0.0403, 0.0619, -0.2097]


def _default_workspace_max() -> list[float]:
    return [-0.0048, 0.1051, -0.1745]


@dataclass
class DvrkSafetyConfig:
    """The robot's limits (metres, degrees, seconds), each with the recorded trials' default.

    Args:
        max_step_m: farthest a command may be from the measured position; a farther one is shortened
            to it. The teleoperation of the recorded trials capped every command at 0.2 mm from the
            current position.
        refuse_step_m: a command farther than this from the measured position is refused, not shortened.
        max_step_deg: largest rotation between a command and the measured orientation; a larger one is
            shortened to it. The recorded commands never rotate away from the measured orientation; the
            default leaves room above the most the measured one turns in a step (docs/robot.md).
        refuse_step_deg: a command rotated further than this from the measured orientation is refused.
        workspace_min, workspace_max: the box (metres, in the controlled arm's base frame) every command
            must stay in: the recorded range of arm 2 over the public trials, 10 mm wider on every side.
        max_quaternion_norm_error: a command's quaternion norm may differ from 1 by this much (it is
            then normalised); more is refused as a malformed command.
        max_data_age_s: the oldest a measured pose (or any subscribed kinematics) may be when the robot
            commands from it, measured from when its header stamp last changed.
        max_camera_age_s: the longest the robot waits for a new frame of every camera in an observation.
        action_timeout_periods: an action must answer an observation within this many control periods;
            a later one is refused (the arm has stopped by then: each command is streamed within one
            period and nothing follows it).
    """

    max_step_m: float = 2e-4
    refuse_step_m: float = 1e-3
    max_step_deg: float = 0.5
    refuse_step_deg: float = 5.0
    workspace_min: list[float] = field(default_factory=_default_workspace_min)
    workspace_max: list[float] = field(default_factory=_default_workspace_max)
    max_quaternion_norm_error: float = 0.1
    max_data_age_s: float = 0.1
    max_camera_age_s: float = 0.1
    action_timeout_periods: float = 2.0

    def __post_init__(self) -> None:
        if not 0 < self.max_step_m <= self.refuse_step_m:
            raise ValueError(
                f"need 0 < max_step_m <= refuse_step_m, got {self.max_step_m} and {self.refuse_step_m}"
            )
        if not 0 < self.max_step_deg <= self.refuse_step_deg:
            raise ValueError(
                f"need 0 < max_step_deg <= refuse_step_deg, got {self.max_step_deg}, {self.refuse_step_deg}"
            )
        low, high = np.asarray(self.workspace_min, float), np.asarray(self.workspace_max, float)
        if low.shape != (3,) or high.shape != (3,) or not np.all(low < high):
            raise ValueError(
                f"workspace_min and workspace_max must be [x, y, z] with min < max, got "
                f"{self.workspace_min} and {self.workspace_max}"
            )
        for name in ("max_data_age_s", "max_camera_age_s", "action_timeout_periods"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")


@dataclass(frozen=True)
class CheckedCommand:
    """A command the limits let through: what is sent, and how far it was from the measured pose."""

    pose: np.ndarray
    shortened: bool
    step_m: float
    step_deg: float


class CommandGuard:
    """Applies DvrkSafetyConfig to each command; remembers the last quaternion sent for continuity."""

    def __init__(self, config: DvrkSafetyConfig):
        self.config = config
        self.low = np.asarray(config.workspace_min, dtype=np.float64)
        self.high = np.asarray(config.workspace_max, dtype=np.float64)
        self.last_quaternion: np.ndarray | None = None
        self.last_measured: np.ndarray | None = None
        """The measured pose the previous goal of the stream was held to (None: no stream under way)."""

    def forget(self) -> None:
        """Start the sign continuity and the jump reference afresh (after the robot stopped commanding)."""
        self.last_quaternion = None
        self.last_measured = None

    def check(self, requested, measured) -> CheckedCommand:
        """The pose to send for `requested`, given the arm's `measured` pose; CommandRefused if none."""
        target = as_pose(requested)
        measured = as_pose(measured)
        if not np.all(np.isfinite(target)):
            raise CommandRefused(f"command {target.tolist()} is not finite: nothing sent")
        norm = float(np.linalg.norm(target[3:]))
        if abs(norm - 1.0) > self.config.max_quaternion_norm_error:
            raise CommandRefused(
                f"command quaternion has norm {norm:.3f}, not a rotation (allowed 1 +- "
                f"{self.config.max_quaternion_norm_error}): nothing sent"
            )
        reference = self.last_quaternion if self.last_quaternion is not None else measured[3:]
        target[3:] = nearer_sign(target[3:] / norm, reference)
        self.check_inside("command", target[:3])

        step_m = float(np.linalg.norm(target[:3] - measured[:3]))
        shortened = False
        if step_m > self.config.refuse_step_m:
            raise CommandRefused(
                f"command is {step_m * MM_PER_M:.3f} mm from the measured position: refused above "
                f"{self.config.refuse_step_m * MM_PER_M:g} mm (per-step limit "
                f"{self.config.max_step_m * MM_PER_M:g} mm); nothing sent"
            )
        if step_m > self.config.max_step_m:
            target[:3] = measured[:3] + (target[:3] - measured[:3]) * (self.config.max_step_m / step_m)
            shortened = True
        measured_q = nearer_sign(measured[3:] / np.linalg.norm(measured[3:]), target[3:])
        step_deg = float(np.degrees(rotation_angle(target[3:], measured_q)))
        if step_deg > self.config.refuse_step_deg:
            raise CommandRefused(
                f"command is rotated {step_deg:.2f} deg from the measured orientation: refused above "
                f"{self.config.refuse_step_deg:g} deg (per-step limit {self.config.max_step_deg:g} deg); "
                "nothing sent"
            )
        if step_deg > self.config.max_step_deg:
            limited = slerp(measured_q, target[3:], self.config.max_step_deg / step_deg)
            target[3:] = nearer_sign(limited, target[3:])
            shortened = True
        self.check_inside("shortened command", target[:3])
        self.last_quaternion = target[3:].copy()
        return CheckedCommand(
            target, shortened, min(step_m, self.config.max_step_m), min(step_deg, self.config.max_step_deg)
        )

    def limit_goal(self, goal, measured, first: bool = False) -> np.ndarray:
        """The goal that may be sent now for `goal` (a pose on the segment toward a checked command), held
        to the per-step limits against `measured`, the newest measured pose: farther than `max_step_m`
        (`max_step_deg`) it is clamped to the limit along the line from `measured`; a unit quaternion
        whatever the input. CommandRefused outside the box; MeasuredJump when `measured` moved beyond the
        refusal line since the previous goal (`first`: the first goal of a stream, no previous one)."""
        goal = as_pose(goal)
        measured = as_pose(measured)
        if not (np.all(np.isfinite(goal)) and np.all(np.isfinite(measured))):
            raise CommandRefused(f"goal {goal.tolist()} or measured pose {measured.tolist()} not finite")
        goal[3:] /= np.linalg.norm(goal[3:])
        measured_q = nearer_sign(measured[3:] / np.linalg.norm(measured[3:]), goal[3:])
        previous = None if first else self.last_measured
        self.last_measured = None
        if previous is not None:
            moved_m = float(np.linalg.norm(measured[:3] - previous[:3]))
            previous_q = previous[3:] / np.linalg.norm(previous[3:])
            turned_deg = float(np.degrees(rotation_angle(measured_q, previous_q)))
            if moved_m > self.config.refuse_step_m or turned_deg > self.config.refuse_step_deg:
                raise MeasuredJump(
                    f"the measured pose jumped {moved_m * MM_PER_M:.3f} mm and {turned_deg:.2f} deg between "
                    f"two goals (refused above {self.config.refuse_step_m * MM_PER_M:g} mm, "
                    f"{self.config.refuse_step_deg:g} deg): stopped commanding"
                )
        step_m = float(np.linalg.norm(goal[:3] - measured[:3]))
        limit_m = self.config.max_step_m * (1.0 - GOAL_MARGIN)
        if step_m > limit_m:
            goal[:3] = measured[:3] + (goal[:3] - measured[:3]) * (limit_m / step_m)
        step_deg = float(np.degrees(rotation_angle(goal[3:], measured_q)))
        limit_deg = self.config.max_step_deg * (1.0 - GOAL_MARGIN)
        if step_deg > limit_deg:
            goal[3:] = nearer_sign(slerp(measured_q, goal[3:], limit_deg / step_deg), goal[3:])
        self.check_inside("goal", goal[:3])
        self.last_measured = measured
        return goal

    def check_inside(self, what: str, position: np.ndarray) -> None:
        """CommandRefused unless `position` (m) lies in the workspace box."""
        outside = (position < self.low) | (position > self.high)
        if np.any(outside):
            axes = ", ".join(
                f"{axis} = {position[i] * MM_PER_M:.1f} mm not in [{self.low[i] * MM_PER_M:.1f}, "
                f"{self.high[i] * MM_PER_M:.1f}]"
                for i, axis in enumerate("xyz")
                if outside[i]
            )
            raise CommandRefused(f"{what} is outside the workspace box ({axes}): nothing sent")
