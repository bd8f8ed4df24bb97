"""A servo stream with no ROS behind it, for the tests of the stream and of the robot's SIGINT step:
a publisher that records what it is handed, and a check that lets every goal through."""

from __future__ import annotations

import threading
import time

import numpy as np

from lerobot_robot_dvrk.servo import ServoStream

START = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
TARGET = np.array([2e-4, 0.0, 0.0, 0.0, 0.0, np.sin(0.005), np.cos(0.005)])


class Recorder:
    def __init__(self):
        self.goals: list[tuple[float, np.ndarray]] = []
        self.stamps: list[int] = []
        self.lock = threading.Lock()

    def __call__(self, goal, stamp_ns):
        with self.lock:
            self.goals.append((time.monotonic(), np.array(goal)))
            self.stamps.append(stamp_ns)


def passes(goal, first):
    return goal


def stream(recorder, check=passes, rate_hz=500.0, segment_s=0.02, continue_s=0.08):
    return ServoStream(recorder, rate_hz=rate_hz, segment_s=segment_s, continue_s=continue_s, check=check)
