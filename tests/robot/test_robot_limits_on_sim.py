"""Each of the robot's limits against the simulated dVRK: the sim in a subprocess on a DDS domain of this
module's own (loopback only), the robot in this process, the sim's log as the record of every goal the
arm received.

Every test connects a fresh robot; each checks what the robot raises and what the sim did (or did not)
receive. The watchdog's time limits are widened here (LIMITS) so that a CI machine whose two cores run
the sim, this process and other tests cannot starve a stream past them by accident; the faults injected
last far longer than the limits, and `test_freshness.py` holds the limits to their exact values.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from helpers.ros import requires_ros, running_sim

pytestmark = requires_ros

PERIOD_S = 0.04
LIMITS = {"max_data_age_s": 0.5, "max_camera_age_s": 0.5, "action_timeout_periods": 10.0}
LATE_S = 0.5
"""An action this long after its observation is late with LIMITS (10 periods = 0.4 s)."""


@pytest.fixture(scope="module")
def sim(synthetic_dataset, tmp_path_factory):
    with running_sim(synthetic_dataset, 0, tmp_path_factory.mktemp("sim")) as process:
        yield process


@pytest.fixture
def make_robot(sim, monkeypatch):
    """Connected robots on the sim's domain (`connected_at`: monotonic time before connecting)."""
    from lerobot_robot_dvrk import Dvrk, DvrkConfig

    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    made = []

    def make(safety_override: dict | None = None, **config):
        from lerobot_robot_dvrk import DvrkSafetyConfig

        safety = DvrkSafetyConfig(**{**LIMITS, **(safety_override or {})})
        robot = Dvrk(DvrkConfig(domain_id=sim.domain, safety=safety, **config))
        robot.connected_at = time.monotonic()
        robot.connect()
        made.append(robot)
        return robot

    yield make
    for robot in made:
        if robot.is_connected:
            robot.disconnect()


@pytest.fixture
def robot(make_robot):
    return make_robot()


@pytest.fixture
def faults(sim, monkeypatch):
    from lerobot_robot_dvrk.ros.sim_control import SimControl

    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    control = SimControl(sim.domain)
    yield control
    control.send("clear")
    time.sleep(0.2)
    control.close()


def state_of(observation: dict) -> np.ndarray:
    from lerobot_robot_dvrk.features import robot_keys

    return np.array([observation[k] for k in robot_keys("observation.state")])


def action(pose: np.ndarray) -> dict:
    from lerobot_robot_dvrk.features import action_dict

    return action_dict(pose)


def goals_since(sim, t: float) -> list[np.ndarray]:
    """The poses of every servo_cp the sim received after monotonic time `t` (give DDS a moment)."""
    time.sleep(0.1)
    return [np.array(e["pose"]) for e in sim.events("servo_cp") if e["t"] > t]


def hold(robot, ticks: int) -> np.ndarray:
    """Command the measured pose for `ticks` periods; returns the last observed state."""
    for _ in range(ticks):
        state = state_of(robot.get_observation())
        robot.send_action(action(state))
        time.sleep(PERIOD_S)
    return state


def test_connecting_sends_nothing_and_the_first_goal_is_the_measured_pose(robot, sim):
    robot.get_observation()
    time.sleep(0.3)
    assert goals_since(sim, robot.connected_at) == [], "a goal reached the arm before the first command"
    observation = robot.get_observation()
    state = state_of(observation)
    assert observation["setpoint.valid.pos"] == 0.0  # nothing commanded yet: setpoints = measured
    target = state.copy()
    target[0] += 1e-4
    before = time.monotonic()
    robot.send_action(action(target))
    goals = goals_since(sim, before)
    np.testing.assert_allclose(goals[0], state, atol=1e-9)
    np.testing.assert_allclose(goals[-1], target, atol=1e-12)


def test_goals_reach_the_controlled_arm_only(robot, sim):
    start = time.monotonic()
    hold(robot, 5)
    assert goals_since(sim, start)
    assert sim.events("violation") == []


def test_a_step_over_the_limit_is_shortened_to_it(robot, sim):
    state = hold(robot, 2)
    state = state_of(robot.get_observation())
    target = state.copy()
    target[1] += 5e-4
    before = time.monotonic()
    sent = robot.send_action(action(target))
    assert sent["y.pos"] - state[1] == pytest.approx(2e-4, abs=2e-5)  # the limit, from the pose at send time
    farthest = max(abs(g[1] - state[1]) for g in goals_since(sim, before))
    assert farthest <= 2e-4 + 2e-5


@pytest.mark.parametrize(
    "offset,match",
    [((3e-3, 0, 0), "3.0.. mm from the measured position: refused above 1 mm"), ((0, 0, 0.05), "outside")],
)
def test_a_jump_or_a_target_outside_the_box_is_refused_and_nothing_is_sent(robot, sim, offset, match):
    from lerobot_robot_dvrk import CommandRefused

    state = hold(robot, 2)
    state = state_of(robot.get_observation())
    target = state.copy()
    target[:3] += offset
    before = time.monotonic()
    with pytest.raises(CommandRefused, match=match):
        robot.send_action(action(target))
    assert all(np.linalg.norm(g[:3] - state[:3]) < 1e-4 for g in goals_since(sim, before))
    # the next command is checked afresh and starts again at the measured pose
    state = state_of(robot.get_observation())
    before = time.monotonic()
    robot.send_action(action(state))
    np.testing.assert_allclose(goals_since(sim, before)[0][:3], state[:3], atol=1e-6)


def test_an_action_that_comes_too_late_is_refused(robot, sim):
    from lerobot_robot_dvrk import StaleData

    state = state_of(robot.get_observation())
    time.sleep(LATE_S)
    before = time.monotonic()
    with pytest.raises(StaleData, match="no new action within 0.400 s of the observation"):
        robot.send_action(action(state))
    assert goals_since(sim, before) == []


@pytest.mark.parametrize(
    "fault,match",
    [
        ("freeze PSM2/measured_cp", r"PSM2/measured_cp \(/PSM2/measured_cp\): no new data for"),
        ("zero_stamp PSM2/measured_cp", r"PSM2/measured_cp .*header stamp 0"),
        ("repeat_stamp PSM1/measured_cp", r"PSM1/measured_cp .*no new data for"),
        ("freeze camera p2_left", r"camera p2_left .*no new frame"),
        ("repeat_stamp camera p3_right", r"camera p3_right .*no new frame"),
    ],
)
def test_stale_data_stops_the_robot_and_names_the_stream(robot, sim, faults, fault, match):
    from lerobot_robot_dvrk import StaleData

    hold(robot, 3)
    faults.send(fault)
    time.sleep(0.8)
    with pytest.raises(StaleData, match=match):
        hold(robot, 30)
    stopped = time.monotonic()
    assert goals_since(sim, stopped) == []


def test_the_stream_stops_by_itself_when_the_measured_pose_goes_stale(make_robot, sim, faults):
    """A slow robot (1 Hz: a 0.5 s segment per command) whose measured pose stops mid-segment."""
    from lerobot_robot_dvrk import StaleData

    robot = make_robot(fps=1, safety_override={"max_data_age_s": 0.2})
    state = state_of(robot.get_observation())
    target = state.copy()
    target[0] += 1.5e-4
    robot.send_action(action(target))
    faults.send("freeze PSM2/measured_cp")
    frozen = time.monotonic()
    time.sleep(0.6)
    late = [e for e in sim.events("servo_cp") if e["t"] > frozen + 0.35]
    assert late == [], "goals kept coming after the measured pose had been stale for the limit"
    last = np.array(sim.events("servo_cp")[-1]["pose"])
    assert not np.allclose(last, target), "the segment ran to its end"
    with pytest.raises(StaleData, match="PSM2/measured_cp"):
        robot.get_observation()


def test_nothing_is_sent_after_disconnect(robot, sim):
    state = hold(robot, 2)
    target = state.copy()
    target[0] += 1e-4
    robot.get_observation()
    robot.send_action(action(target))  # a segment under way
    robot.disconnect()
    gone_ns = time.time_ns()
    time.sleep(0.2)
    assert all(e["stamp_ns"] <= gone_ns for e in sim.events("servo_cp"))
