"""The watchdog's streams on a clock the test drives: the exact limits, without ROS or timing noise."""

from __future__ import annotations

import threading

import pytest

from lerobot_robot_dvrk.freshness import Stream
from lerobot_robot_dvrk.safety import DvrkSafetyConfig, StaleData


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_every_default_limit_is_the_documented_one():
    """Each default of docs/robot.md's safety table, by value: changing one is a visible decision."""
    from dataclasses import asdict

    from lerobot_robot_dvrk import DvrkConfig
    from lerobot_teleoperator_dvrk import DvrkMtmConfig

    assert asdict(DvrkSafetyConfig()) == {
        "max_step_m": 2e-4,
        "refuse_step_m": 1e-3,
        "max_step_deg": 0.5,
        "refuse_step_deg": 5.0,
        "workspace_min": [-0.0403, 0.0619, -0.2097],
        "workspace_max": [-0.0048, 0.1051, -0.1745],
        "max_quaternion_norm_error": 0.1,
        "max_data_age_s": 0.1,
        "max_camera_age_s": 0.1,
        "action_timeout_periods": 2.0,
    }
    robot = DvrkConfig()
    assert (robot.fps, robot.servo_rate_hz, robot.segment_fraction) == (25, 500.0, 0.5)
    teleop = DvrkMtmConfig()
    assert (teleop.max_data_age_s, teleop.mapping, teleop.scale) == (0.1, "absolute", 1.0)


def test_a_stream_is_fresh_up_to_its_limit_and_stale_after():
    clock = Clock()
    stream = Stream("PSM2/measured_cp", clock)
    with pytest.raises(StaleData, match="PSM2/measured_cp: no message received"):
        stream.fresh(0.1)
    stream.update("pose", stamp_ns=1)
    clock.t += 0.1
    assert stream.fresh(0.1).value == "pose"
    clock.t += 0.001
    with pytest.raises(StaleData, match=r"no new data for 0.101 s \(limit 0.1 s\)"):
        stream.fresh(0.1)


def test_a_message_repeating_an_old_stamp_does_not_refresh_the_stream():
    clock = Clock()
    stream = Stream("PSM1/measured_cp", clock)
    stream.update("a", stamp_ns=5)
    for _ in range(5):
        clock.t += 0.03
        stream.update("a", stamp_ns=5)
    with pytest.raises(StaleData, match="no new data for 0.150 s"):
        stream.fresh(0.1)
    stream.update("b", stamp_ns=6)
    assert stream.fresh(0.1).value == "b"


def test_a_zero_stamp_is_invalid_data_at_any_age():
    stream = Stream("PSM2/measured_cp", Clock())
    stream.update("pose", stamp_ns=0)
    with pytest.raises(StaleData, match="header stamp 0 \\(CRTK: invalid data\\)"):
        stream.fresh(10.0)


def test_waiting_for_a_new_frame_returns_at_once_or_when_one_comes():
    stream = Stream("camera p1_left", unit="frame")
    stream.update("frame 1", stamp_ns=1)
    assert stream.wait_new_stamp(None, 0.1).value == "frame 1"
    threading.Timer(0.05, lambda: stream.update("frame 2", stamp_ns=2)).start()
    assert stream.wait_new_stamp(1, 1.0).value == "frame 2"


def test_a_frame_sent_again_with_its_stamp_is_not_a_new_frame():
    stream = Stream("camera p2_left", unit="frame")
    stream.update("frame 1", stamp_ns=1)
    threading.Timer(0.02, lambda: stream.update("frame 1 again", stamp_ns=1)).start()
    with pytest.raises(StaleData, match="camera p2_left: no new frame for 0.1 s"):
        stream.wait_new_stamp(1, 0.1)
