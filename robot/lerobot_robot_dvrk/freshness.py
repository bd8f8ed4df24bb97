"""How fresh each subscribed stream is, and the error that says which one went stale.

A stream's age counts from when its header stamp last changed, on the robot's monotonic clock: a
publisher that stops, or one that repeats an old message, ages alike, and no clock is compared across
machines. CRTK marks invalid data with a header stamp of 0, which is refused whatever its age.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from lerobot_robot_dvrk.safety import StaleData


@dataclass
class Sample:
    """The latest message of a stream: its value, its header stamp (ns), when it arrived, its number."""

    value: Any
    stamp_ns: int
    received_t: float
    fresh_since_t: float
    """When the header stamp took its current value (the arrival of the first message carrying it)."""
    sequence: int


class Stream:
    """The latest sample of one topic, updated from a subscription callback, read by the robot."""

    def __init__(self, name: str, clock: Callable[[], float] = time.monotonic, unit: str = "data"):
        self.name = name
        self.unit = unit
        """What a message is, in errors: "data", or "frame" for a camera."""
        self._clock = clock
        self._changed = threading.Condition()
        self.latest: Sample | None = None

    def update(self, value: Any, stamp_ns: int) -> None:
        now = self._clock()
        with self._changed:
            previous = self.latest
            same_stamp = previous is not None and previous.stamp_ns == stamp_ns
            self.latest = Sample(
                value=value,
                stamp_ns=stamp_ns,
                received_t=now,
                fresh_since_t=previous.fresh_since_t if same_stamp else now,
                sequence=(previous.sequence + 1) if previous is not None else 1,
            )
            self._changed.notify_all()

    def fresh(self, max_age_s: float) -> Sample:
        """The latest sample, or StaleData naming the stream and what is wrong with it."""
        sample = self.latest
        if sample is None:
            raise StaleData(f"{self.name}: no message received: stopped commanding")
        if sample.stamp_ns == 0:
            raise StaleData(f"{self.name}: header stamp 0 (CRTK: invalid data): stopped commanding")
        age = self._clock() - sample.fresh_since_t
        if age > max_age_s:
            raise StaleData(
                f"{self.name}: no new {self.unit} for {age:.3f} s (limit {max_age_s:g} s): stopped commanding"
            )
        return sample

    def wait_new_stamp(self, stamp_ns: int | None, timeout_s: float) -> Sample:
        """The first sample whose header stamp differs from `stamp_ns` (at once if there is one), waiting
        up to `timeout_s`; StaleData if none comes, or if it is stale itself. A message re-sent with the
        stamp already seen (a retransmission, not a new frame) does not count."""
        deadline = self._clock() + timeout_s
        with self._changed:
            while self.latest is None or self.latest.stamp_ns == stamp_ns:
                remaining = deadline - self._clock()
                if remaining <= 0:
                    waited = "no message received" if self.latest is None else f"no new {self.unit}"
                    raise StaleData(f"{self.name}: {waited} for {timeout_s:g} s: stopped commanding")
                self._changed.wait(remaining)
        return self.fresh(timeout_s)

    def wait_first(self, timeout_s: float) -> bool:
        """Whether a first message arrives within `timeout_s`."""
        deadline = self._clock() + timeout_s
        with self._changed:
            while self.latest is None:
                remaining = deadline - self._clock()
                if remaining <= 0:
                    return False
                self._changed.wait(remaining)
        return True
