"""Stream `servo_cp` goals between the policy's commands, at the arm's rate, on a thread of its own.

A dVRK takes each `servo_cp` goal as reachable within one control tick; a command of the dataset moves
the arm up to 0.2 mm per 40 ms period. So each accepted command becomes a segment: goals from where the
stream is (the last goal sent, or the measured pose when the stream starts) to the command, linear in
position and slerp in rotation, timed by the clock so that a late wake-up sends a goal further along,
never a jump. A segment lasts a fraction of the period and ends at the command; after it nothing is sent
until the next command, so the arm holds there (the dVRK keeps servoing to its last goal).

Every goal of a segment carries the header stamp of its command (when the command was accepted), so a
receiver tells one command's goals from the next one's. Before every goal the stream hands it to `check`,
which holds it to the limits against the measured pose newest at that moment and returns what may be
sent (`safety.CommandGuard.limit_goal`: a lagging arm gets goals clamped to the per-step limit from
where it is, not from where the goals were); a failing check or publish, or any error of the stream's
own, halts the stream and is kept as the fault the robot raises at its next call.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np

from lerobot_robot_dvrk.poses import interpolate

Publish = Callable[[np.ndarray, int], None]
"""Sends one goal (a 7-vector pose) with a header stamp (ns)."""
Check = Callable[[np.ndarray, bool], np.ndarray]
"""Given a goal and whether it is the first of a new stream, the goal that may be sent now; raises to
stop the stream."""


class ServoStream:
    """Goals to the arm: the first of a stream at the measured pose, then segments to each command.

    Args:
        publish: sends one goal (a 7-vector pose) to the arm, with its stamp.
        rate_hz: goals per second within a segment; None sends each command once, as one goal.
        segment_s: how long a segment takes to reach its command.
        continue_s: a command this soon after the previous one continues the stream from its last goal;
            a later one starts a new stream at the measured pose.
        continue_m: nor does a command continue the stream when the arm is farther than this from its
            last goal (something else moved it): the new stream starts where the arm is.
        check: called with every goal before it is sent (and whether it starts a new stream): returns the
            goal to send, held to the limits against the newest measured pose, or raises (stale data, a
            jump of the measured pose): the stream stops.
        clock: a monotonic clock in seconds.
        stamp_clock: the clock of the commands' header stamps, in ns (the ROS node's).
    """

    def __init__(
        self,
        publish: Publish,
        rate_hz: float | None,
        segment_s: float,
        continue_s: float,
        check: Check,
        continue_m: float = np.inf,
        clock: Callable[[], float] = time.monotonic,
        stamp_clock: Callable[[], int] = time.time_ns,
    ):
        if rate_hz is not None and rate_hz <= 0:
            raise ValueError(f"servo rate must be positive (or None), got {rate_hz}")
        self._publish = publish
        self.rate_hz = rate_hz
        self.segment_s = segment_s
        self.continue_s = continue_s
        self.continue_m = continue_m
        self._check = check
        self._clock = clock
        self._stamp_clock = stamp_clock
        self._stamp = 0
        self._lock = threading.Condition()
        self._send_lock = threading.Lock()
        self._start: np.ndarray | None = None
        self._target: np.ndarray | None = None
        self._t0 = 0.0
        self._s = 0.0
        self._last_goal: np.ndarray | None = None
        self._first = False
        """Whether the next goal starts a new stream."""
        self._last_command_t = -np.inf
        self._closed = False
        self._interrupted = threading.Event()
        self.fault: Exception | None = None
        self.goals_sent = 0
        self.last_sent: np.ndarray | None = None
        """The last goal published (kept after the stream halts)."""
        self.last_send_t: float | None = None
        self._thread: threading.Thread | None = None
        if rate_hz is not None:
            self._thread = threading.Thread(target=self._run, name="dvrk-servo-stream", daemon=True)
            self._thread.start()

    def commanding(self, now: float) -> bool:
        """Whether a command was sent within `continue_s` of `now` (the stream is live)."""
        with self._lock:
            return self._last_goal is not None and now - self._last_command_t <= self.continue_s

    @property
    def streaming(self) -> bool:
        """Whether a segment is under way (goals are still to be sent)."""
        with self._lock:
            return self._target is not None

    def command(self, target: np.ndarray, measured: np.ndarray) -> np.ndarray:
        """Start the segment to `target` and send its first goal now; returns that goal as sent.

        The first goal of a new stream is the measured pose itself, so that taking control of the arm
        never moves it; a command continuing a stream sends its first step along the segment. Without a
        rate the command is sent as one goal, after the measured pose when it starts a new stream.
        """
        with self._send_lock:
            now = self._clock()
            with self._lock:
                if self._closed:
                    raise RuntimeError("the servo stream is closed: nothing sent")
                if self.fault is not None:
                    raise self.fault
                measured = np.asarray(measured, dtype=np.float64).copy()
                continuing = (
                    self._last_goal is not None
                    and now - self._last_command_t <= self.continue_s
                    and np.linalg.norm(self._last_goal[:3] - measured[:3]) <= self.continue_m
                )
                start = self._last_goal if continuing else measured
                self._last_command_t = now
                self._stamp = self._stamp_clock()
                target = np.asarray(target, dtype=np.float64).copy()
                self._first = not continuing
                if self.rate_hz is None:
                    goals = [target] if continuing else [start, target]
                else:
                    self._start, self._target, self._t0 = start, target, now
                    # Continuing: the first step of the segment goes out now, not a repeat of the last goal.
                    self._s = min(1.0, 1.0 / (self.rate_hz * self.segment_s)) if continuing else 0.0
                    goals = [interpolate(start, target, self._s)]
                    if self._s >= 1.0:
                        self._start = self._target = None
                    self._lock.notify_all()
            sent = [self._send(goal, now) for goal in goals]
            return sent[0]

    def halt(self) -> None:
        """Stop sending at once (a goal being sent finishes first); the next command starts a new stream
        at the measured pose."""
        with self._send_lock, self._lock:
            self._start = self._target = None
            self._last_goal = None
            self._last_command_t = -np.inf

    def interrupt(self) -> None:
        """Send nothing more, not even the rest of the segment under way, until `close`. Safe to call
        from a signal handler: it takes no lock the interrupted thread may hold."""
        self._interrupted.set()

    @property
    def interrupted(self) -> bool:
        return self._interrupted.is_set()

    def clear_fault(self) -> None:
        with self._lock:
            self.fault = None

    def close(self) -> None:
        """Halt and end the thread; nothing is sent after this returns."""
        with self._lock:
            self._closed = True
            self._start = self._target = None
            self._lock.notify_all()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        with self._send_lock:  # a send under way finishes before close returns
            pass

    def _fraction(self, now: float) -> float:
        return 1.0 if self.segment_s <= 0 else min(1.0, max(0.0, (now - self._t0) / self.segment_s))

    def _send(self, goal: np.ndarray, now: float) -> np.ndarray:
        """Check, then publish one goal; returns it as sent (the caller holds the send lock, so goals go
        out in order)."""
        with self._lock:
            if self._closed or self._interrupted.is_set():
                return goal
            first = self._first
        try:
            goal = self._check(goal, first)
            if self._interrupted.is_set():  # came while the goal was checked: it is not sent
                return goal
            self._publish(goal, self._stamp)
        except Exception as err:
            self._fail(err)
            raise
        with self._lock:
            self._first = False
            self._last_goal = goal.copy()
            self.goals_sent += 1
            self.last_sent = goal.copy()
            self.last_send_t = now
        return goal

    def _fail(self, err: Exception) -> None:
        """Halt on `err`, kept as the fault the robot raises next."""
        with self._lock:
            self.fault = err
            self._start = self._target = None
            self._last_goal = None

    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        next_t = self._clock()
        while True:
            with self._lock:
                while not self._closed and self._target is None:
                    self._lock.wait()
                    next_t = self._clock() + period
                if self._closed:
                    return
            delay = next_t - self._clock()
            if delay > 0:
                time.sleep(delay)
            with self._send_lock:
                now = self._clock()
                next_t = max(next_t + period, now)
                try:
                    with self._lock:
                        if self._closed:
                            return
                        if self._target is None:
                            continue
                        s = self._s = max(self._s, self._fraction(now))
                        goal = interpolate(self._start, self._target, s)
                        if s >= 1.0:
                            self._start = self._target = None
                    self._send(goal, now)
                except Exception as err:  # whatever it is, kept in self.fault: the robot raises it next
                    if self.fault is not err:
                        self._fail(err)
