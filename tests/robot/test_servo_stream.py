"""The servo stream on its own (no ROS): what it sends between commands, and that it stops."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from helpers.servo_stream import START, TARGET, Recorder, passes, stream

from lerobot_robot_dvrk.poses import interpolate
from lerobot_robot_dvrk.safety import StaleData
from lerobot_robot_dvrk.servo import ServoStream


def test_a_new_stream_starts_at_the_measured_pose_and_ends_exactly_at_the_command():
    sent = Recorder()
    servo = stream(sent)
    try:
        first = servo.command(TARGET, START)
        time.sleep(0.1)
    finally:
        servo.close()
    np.testing.assert_array_equal(first, START)
    goals = np.array([g for _, g in sent.goals])
    np.testing.assert_array_equal(goals[0], START)
    np.testing.assert_array_equal(goals[-1], TARGET)
    assert 3 <= len(goals) <= 20  # about segment_s * rate_hz goals, whatever the scheduling
    steps = np.diff(goals[:, 0])
    assert np.all(steps >= 0) and steps.max() <= TARGET[0] - START[0]
    # every goal lies on the segment: position and rotation at the same fraction
    for goal in goals:
        s = goal[0] / TARGET[0]
        np.testing.assert_allclose(goal, interpolate(START, TARGET, s), atol=1e-12)


def test_nothing_is_sent_after_the_segment_and_after_close():
    sent = Recorder()
    servo = stream(sent)
    servo.command(TARGET, START)
    time.sleep(0.1)
    count = len(sent.goals)
    time.sleep(0.1)
    assert len(sent.goals) == count  # the arm holds its last goal: the stream is silent
    servo.command(TARGET, START)
    servo.close()
    closed_at = time.monotonic()
    time.sleep(0.05)
    assert all(t <= closed_at for t, _ in sent.goals)
    with pytest.raises(RuntimeError, match="closed"):
        servo.command(TARGET, START)


def test_a_command_soon_after_the_last_continues_from_its_goal():
    sent = Recorder()
    servo = stream(sent, continue_s=1.0)  # "soon" whatever a loaded machine's scheduling
    try:
        servo.command(TARGET, START)
        time.sleep(0.04)
        farther = TARGET.copy()
        farther[0] = 4e-4
        first = servo.command(farther, measured=START)  # START is stale by now: not used
        time.sleep(0.06)
    finally:
        servo.close()
    assert TARGET[0] < first[0] <= farther[0]
    np.testing.assert_array_equal(sent.goals[-1][1], farther)
    # every goal carries its command's stamp: two commands, two stamps, in order
    assert len(set(sent.stamps)) == 2 and sent.stamps == sorted(sent.stamps)


def test_a_command_does_not_continue_a_stream_the_arm_has_left():
    """The arm found far from the stream's last goal (moved by something else): start at the arm."""
    sent = Recorder()
    servo = ServoStream(sent, 500.0, segment_s=0.02, continue_s=0.08, check=passes, continue_m=1e-3)
    try:
        servo.command(TARGET, START)
        time.sleep(0.03)
        elsewhere = START.copy()
        elsewhere[1] = 5e-3
        first = servo.command(elsewhere, measured=elsewhere)
    finally:
        servo.close()
    np.testing.assert_array_equal(first, elsewhere)


def test_a_failing_check_halts_the_stream_and_is_kept_as_its_fault():
    sent = Recorder()
    stale = threading.Event()

    def check(goal, first):
        if stale.is_set():
            raise StaleData("PSM2/measured_cp: no new data")
        return goal

    servo = stream(sent, check=check, segment_s=0.2)
    try:
        servo.command(TARGET, START)
        time.sleep(0.02)
        stale.set()
        time.sleep(0.05)
        count = len(sent.goals)
        time.sleep(0.05)
        assert len(sent.goals) == count
        assert isinstance(servo.fault, StaleData)
        with pytest.raises(StaleData):
            servo.command(TARGET, START)
    finally:
        servo.close()


def test_without_a_rate_each_command_is_one_goal_after_the_measured_pose():
    sent = Recorder()
    servo = stream(sent, rate_hz=None, continue_s=1e9)
    try:
        servo.command(TARGET, START)
        farther = TARGET.copy()
        farther[0] = 4e-4
        servo.command(farther, measured=TARGET)
    finally:
        servo.close()
    # a new stream starts at the measured pose; a command continuing it is its one goal
    np.testing.assert_array_equal([g for _, g in sent.goals], [START, TARGET, farther])


def test_every_goal_goes_through_the_check_and_what_it_returns_is_sent():
    sent, seen = Recorder(), []

    def clamp(goal, first):
        seen.append(first)
        held = goal.copy()
        held[0] = min(held[0], 1e-4)
        return held

    servo = stream(sent, check=clamp, rate_hz=None, continue_s=1e9)
    try:
        servo.command(TARGET, START)
        servo.command(TARGET, START)
    finally:
        servo.close()
    assert seen == [True, False, False]  # only the first goal of the stream starts it
    assert [g[0] for _, g in sent.goals] == [0.0, 1e-4, 1e-4]


def test_an_error_of_the_stream_itself_halts_it_and_is_kept_as_its_fault():
    sent = Recorder()
    calls = []

    def publish(goal, stamp):
        calls.append(goal)
        if len(calls) == 3:
            raise OSError("the publisher's transport failed")
        sent(goal, stamp)

    servo = ServoStream(publish, 500.0, segment_s=0.2, continue_s=0.08, check=passes)
    try:
        servo.command(TARGET, START)
        deadline = time.monotonic() + 30
        while servo.fault is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert isinstance(servo.fault, OSError)
        assert not servo.streaming and len(sent.goals) == 2  # the two goals before it, none after
        with pytest.raises(OSError):
            servo.command(TARGET, START)
    finally:
        servo.close()
