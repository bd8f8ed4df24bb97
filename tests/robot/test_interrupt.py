"""The robot's SIGINT step on its own (no ROS): the arm stops at once, and the KeyboardInterrupt reaches
the program where it breaks nothing."""

from __future__ import annotations

import os
import queue
import signal
import time

import numpy as np
import pytest
from helpers.servo_stream import START, TARGET, Recorder, stream

from lerobot_robot_dvrk.interrupt import SigintStop


@pytest.fixture
def default_handler():
    """Python's own SIGINT handler in place (a background job starts with SIG_IGN), put back after."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


def sigint() -> None:
    """SIGINT to this process, and time for its handler to run (in the sleep)."""
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(0.01)


def test_the_first_ctrl_c_stops_the_stream_and_is_raised_by_the_next_call_only(default_handler):
    """Nothing raises where the main thread was (here: queue puts, where LeRobot's image writer would
    lose an item and hang), no goal follows, and the interrupt is owed once."""
    sent = Recorder()
    servo = stream(sent, segment_s=0.5)
    sigint_stop = SigintStop(servo.interrupt).install()
    try:
        servo.command(TARGET, START)
        time.sleep(0.05)
        items: queue.Queue[int] = queue.Queue()
        try:
            os.kill(os.getpid(), signal.SIGINT)
            for i in range(20_000):  # the handler runs in here
                items.put(i)
        except KeyboardInterrupt:
            pytest.fail("the first Ctrl-C raised where the main thread was")
        interrupted_at = time.monotonic()
        time.sleep(0.1)
        assert servo.interrupted
        assert items.qsize() == items.unfinished_tasks == 20_000
        assert all(t <= interrupted_at for t, _ in sent.goals)
        assert not np.array_equal(sent.goals[-1][1], TARGET)  # the segment was cut short
        assert sigint_stop.take_owed() is True
        assert sigint_stop.take_owed() is False  # raised once
    finally:
        sigint_stop.restore()
        servo.close()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_second_ctrl_c_raises_at_once(default_handler):
    servo = stream(Recorder())
    sigint_stop = SigintStop(servo.interrupt).install()
    try:
        sigint()
        with pytest.raises(KeyboardInterrupt):
            sigint()
        assert sigint_stop.take_owed() is False  # the one raised is the one owed
    finally:
        sigint_stop.restore()
        servo.close()


def test_a_program_that_handles_sigint_gets_it_at_once_after_the_stop():
    calls: list[bool] = []
    servo = stream(Recorder())
    before = signal.signal(signal.SIGINT, lambda *_: calls.append(servo.interrupted))
    sigint_stop = SigintStop(servo.interrupt).install()
    try:
        sigint()
        assert calls == [True]  # the stream was stopped before the program's handler ran
        assert sigint_stop.take_owed() is False
    finally:
        sigint_stop.restore()
        servo.close()
        signal.signal(signal.SIGINT, before)


def test_an_ignored_sigint_still_stops_the_stream():
    servo = stream(Recorder())
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    sigint_stop = SigintStop(servo.interrupt).install()
    try:
        sigint()
        assert servo.interrupted
        assert sigint_stop.take_owed() is False
        assert signal.getsignal(signal.SIGINT) == sigint_stop._handle
    finally:
        sigint_stop.restore()
        servo.close()
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
        signal.signal(signal.SIGINT, before)
