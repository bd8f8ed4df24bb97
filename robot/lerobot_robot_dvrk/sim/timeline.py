"""Which sample of the trial the simulated dVRK shows, in step with the robot that drives it.

The sim waits on the trial's first sample until the robot sends its first command, then shows each next
sample once the robot has answered the current one: a goal of a new command (a new header stamp: every
goal of one command carries its stamp) came in, and then none for `quiet_s` (the command's goals are
all in, so arm 2 has answered it). So a robot that reads every camera frame once and answers it sees
every sample once, in order, however loaded the machine is: a late robot slows the trial down instead
of skipping samples of it. One exception, at an episode's start: while waiting, every camera tick is a new
frame, and a robot whose reader lags may take one of those, still queued, for its second tick's frame;
its answer then comes before the second sample is shown and counts for nothing, so it sees the second
sample twice, and every sample once, in order, after it.

The kinematics of the sample to come (arm 1, the joints, the MTM: the operator's hand, showing that
sample's command) are shown from the moment the robot has answered the current sample, before that
sample's frames: a robot reading them right after a frame reads that frame's sample.

After the last sample the sim holds it. Once no command has come for `restart_after_s` (the pause
between two of LeRobot's episodes, or a robot that stopped mid-episode) it rewinds to the first sample
and waits again: each episode LeRobot records starts with the trial's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

WAITING = "waiting"
PLAYING = "playing"
ENDED = "ended"


@dataclass
class Timeline:
    length: int
    """Samples in the trial."""
    restart_after_s: float = 0.25
    quiet_s: float = 0.01
    state: str = WAITING
    sample: int = 0
    """The sample the cameras and arm 1 show."""
    mtm_sample: int = 0
    """The sample whose kinematics (arm 1, the joints, the MTM's command) are shown."""
    episodes_started: int = 0
    answered: bool = False
    """Whether the robot has answered the sample shown."""
    _last_command_t: float | None = field(default=None, repr=False)
    _last_stamp: int | None = field(default=None, repr=False)

    def command(self, now: float, stamp_ns: int) -> bool:
        """A goal for arm 2 arrived, stamped `stamp_ns`; returns whether it started an episode."""
        self._last_command_t = now
        new = stamp_ns != self._last_stamp
        self._last_stamp = stamp_ns
        started = self.state == WAITING
        if started:
            self.state = PLAYING
            self.episodes_started += 1
        if self.state == PLAYING and (new or started) and not self.answered:
            self.answered = True
            self.mtm_sample = min(self.sample + 1, self.length - 1)
        return started

    def tick(self, now: float) -> list[str]:
        """At a state tick: show the next sample if the robot answered ('advanced', or 'ended' after the
        last), or rewind after a pause ('rewound')."""
        if self.state == PLAYING and self.answered:
            if self._last_command_t is not None and now - self._last_command_t < self.quiet_s:
                return []
            if self.sample + 1 >= self.length:
                self.state = ENDED
                return ["ended"]
            self.sample += 1
            self.answered = False
            return ["advanced"]
        if self.state != WAITING and self._quiet(now):
            self.state, self.sample, self.mtm_sample, self.answered = WAITING, 0, 0, False
            return ["rewound"]
        return []

    @property
    def live_frames(self) -> bool:
        """Whether the cameras show a still scene (waiting, or holding the last sample): every camera tick
        is then a new frame. While playing, a sample's frame is new once, when it is shown; the camera
        ticks until the robot answers re-send it with its stamp (a frame lost on the way arrives
        again, and a robot that already has it sees no new frame)."""
        return self.state != PLAYING

    @property
    def playing_sample(self) -> int | None:
        """The sample whose recorded disturbance arm 2 follows, None when the trial is not playing."""
        return self.sample if self.state == PLAYING else None

    def _quiet(self, now: float) -> bool:
        return self._last_command_t is None or now - self._last_command_t >= self.restart_after_s
