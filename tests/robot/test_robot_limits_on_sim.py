"""Each of the robot's limits against the simulated dVRK: the sim in a subprocess on a DDS domain of this
module's own (loopback only), the robot in this process, the sim's log as the record of every goal the
arm received.

Every test connects a fresh robot; each checks what the robot raises and what the sim did (or did not)
receive, and every goal the sim received from any test's robot is held to the limits as received
(`goal_problems`: within the cap of the arm, inside the box, a unit quaternion). Waiting is on counts
(the goals the robot sent have all come in), never on a sleep. The watchdog's time limits are widened
here (LIMITS) so that a CI machine whose two cores run the sim, this process and other tests cannot
starve a stream past them by accident; the faults injected last far longer than the limits, and
`test_freshness.py` holds the limits to their exact values.
"""

from __future__ import annotations

import os
import re
import signal
import threading
import time

import numpy as np
import pytest
from helpers.ros import WAIT_S, SimOperator, checked_sim, goal_problems, requires_ros, state_of, until

pytestmark = requires_ros

PERIOD_S = 0.04
LIMITS = {"max_data_age_s": 2.0, "max_camera_age_s": 2.0, "action_timeout_periods": 50.0}
LATE_S = 2.5
"""An action this long after its observation is late with LIMITS (50 periods = 2 s)."""
SLOW = {"fps": 1, "segment_fraction": 1.0}
"""A robot whose every segment lasts a second: one under way when something stops the stream."""
SLOW_AGE_S = 5.0
"""A slow robot's next observation may come a segment after the sim showed its frame; and its 1 s
segments must outlast a stall of the sim on a loaded machine (unless a test sets its own limit)."""


@pytest.fixture(scope="module")
def sim(synthetic_dataset, tmp_path_factory):
    with checked_sim(synthetic_dataset, 0, tmp_path_factory.mktemp("sim")) as process:
        yield process


@pytest.fixture
def make_robot(sim, monkeypatch):
    """Connected robots on the sim's domain (`connected_ns`: the ROS clock before connecting)."""
    from lerobot_robot_dvrk import Dvrk, DvrkConfig

    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    made = []

    def make(safety_override: dict | None = None, **config):
        from lerobot_robot_dvrk import DvrkSafetyConfig

        slow = {"max_camera_age_s": SLOW_AGE_S, "max_data_age_s": SLOW_AGE_S}
        slow = slow if config.get("fps") == SLOW["fps"] else {}
        safety = DvrkSafetyConfig(**{**LIMITS, **slow, **(safety_override or {})})
        robot = Dvrk(DvrkConfig(domain_id=sim.domain, safety=safety, **config))
        robot.connected_ns = time.time_ns()
        robot.connect()
        made.append(robot)
        return robot

    yield make
    for robot in made:
        if robot.is_connected:
            robot.disconnect()
    problems = goal_problems(sim.goals(made[0].connected_ns)) if made else []
    assert problems == [], problems[:10]


@pytest.fixture
def robot(make_robot):
    return make_robot()


@pytest.fixture
def faults(sim, monkeypatch):
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    operator = SimOperator(sim)
    yield operator
    operator.close()


def action(pose: np.ndarray) -> dict:
    from lerobot_robot_dvrk.features import action_dict

    return action_dict(pose)


def received(sim, robot) -> list[np.ndarray]:
    """Every goal of `robot` the sim received, once its stream is done and its last goal is in."""
    stream = robot._stream
    until(lambda: not stream.streaming, "end of the segment")
    if stream.last_sent is None:
        return []
    return [np.array(e["pose"]) for e in arrived(sim, robot)]


def arrived(sim, robot) -> list[dict]:
    """The sim's log of `robot`'s goals, once the last goal the robot has sent is the last in it (read
    again at each poll: a goal the stream sends meanwhile is waited for too)."""

    def complete():
        last = robot._stream.last_sent
        goals = sim.goals(robot.connected_ns)
        return goals if goals and np.array_equal(goals[-1]["pose"], last) else None

    return until(complete, "last goal at the sim")


def hold(robot, ticks: int) -> np.ndarray:
    """Command the measured pose for `ticks` periods; returns the last observed state."""
    for _ in range(ticks):
        state = state_of(robot.get_observation())
        robot.send_action(action(state))
        time.sleep(PERIOD_S)
    return state


def test_connecting_sends_nothing_and_the_first_goal_is_the_measured_pose(robot, sim):
    robot.get_observation()
    assert robot._stream.goals_sent == 0 and sim.goals(robot.connected_ns) == []
    observation = robot.get_observation()
    state = state_of(observation)
    assert observation["setpoint.valid.pos"] == 0.0  # nothing commanded yet: setpoints = measured
    target = state.copy()
    target[0] += 1e-4
    robot.send_action(action(target))
    goals = received(sim, robot)
    np.testing.assert_allclose(goals[0], state, atol=1e-9)
    assert len(goals) > 1  # then the segment toward the command (where the arm, answering, lets it)


def test_without_a_servo_rate_the_first_goal_is_still_the_measured_pose(make_robot, sim):
    robot = make_robot(servo_rate_hz=0)
    state = state_of(robot.get_observation())
    target = state.copy()
    target[2] += 1e-4
    robot.send_action(action(target))
    np.testing.assert_allclose(received(sim, robot), [state, target], atol=1e-9)


def test_goals_reach_the_controlled_arm_only(robot, sim):
    hold(robot, 5)
    assert received(sim, robot)
    assert sim.events("violation") == []


def test_a_step_over_the_limit_is_shortened_to_it(robot, sim):
    hold(robot, 2)
    state = state_of(robot.get_observation())
    target = state.copy()
    target[1] += 5e-4
    count = len(received(sim, robot))
    sent = robot.send_action(action(target))
    assert sent["y.pos"] - state[1] == pytest.approx(2e-4, abs=2e-5)  # the limit, from the pose at send time
    farthest = max(abs(g[1] - state[1]) for g in received(sim, robot)[count:])
    assert farthest <= 2e-4 + 2e-5


@pytest.mark.parametrize(
    "offset,match",
    [((3e-3, 0, 0), "3.0.. mm from the measured position: refused above 1 mm"), ((0, 0, 0.05), "outside")],
)
def test_a_jump_or_a_target_outside_the_box_is_refused_and_nothing_is_sent(robot, sim, offset, match):
    from lerobot_robot_dvrk import CommandRefused

    hold(robot, 2)
    state = state_of(robot.get_observation())
    target = state.copy()
    target[:3] += offset
    count = len(received(sim, robot))
    with pytest.raises(CommandRefused, match=match):
        robot.send_action(action(target))
    assert len(received(sim, robot)) == count
    # the next command is checked afresh and starts again at the measured pose
    state = state_of(robot.get_observation())
    robot.send_action(action(state))
    np.testing.assert_allclose(received(sim, robot)[count][:3], state[:3], atol=1e-6)


def test_an_action_that_comes_too_late_is_refused(robot, sim):
    from lerobot_robot_dvrk import StaleData

    state = state_of(robot.get_observation())
    time.sleep(LATE_S)  # the lateness under test, not a synchronisation
    with pytest.raises(StaleData, match="no new action within 2.000 s of the observation"):
        robot.send_action(action(state))
    assert robot._stream.goals_sent == 0 and received(sim, robot) == []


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
    faults(fault)
    with pytest.raises(StaleData, match=match):
        hold(robot, 1000)  # stops as soon as the fault is older than the limit
    count = len(received(sim, robot))
    assert robot._stream.goals_sent == count and not robot._stream.streaming


def test_the_stream_stops_by_itself_when_the_measured_pose_goes_stale(make_robot, sim, faults):
    """A slow robot (a 1 s segment per command) whose measured pose stops mid-segment."""
    from lerobot_robot_dvrk import StaleData

    robot = make_robot(**SLOW, safety_override={"max_data_age_s": 0.2})
    state = state_of(robot.get_observation())
    target = state.copy()
    target[0] += 1.5e-4
    robot.send_action(action(target))
    faults("freeze PSM2/measured_cp")
    goals = received(sim, robot)  # the stream ended on its own
    assert isinstance(robot._stream.fault, StaleData)
    assert not np.allclose(goals[-1], target), "the segment ran to its end"
    with pytest.raises(StaleData, match="PSM2/measured_cp"):
        robot.get_observation()


def test_a_fault_clears_once_its_stream_is_fresh_again(robot, sim, faults):
    from lerobot_robot_dvrk import StaleData

    hold(robot, 2)
    faults("drop PSM2/measured_cp 5.0")
    with pytest.raises(StaleData, match="PSM2/measured_cp"):
        hold(robot, 1000)
    count = len(received(sim, robot))
    observation = until(lambda: _observe(robot), "fresh measured pose once the drop ended")
    state = state_of(observation)
    robot.send_action(action(state))  # sent: the fault is gone, the stream starts at the measured pose
    np.testing.assert_allclose(received(sim, robot)[count], state, atol=1e-9)


def _observe(robot):
    from lerobot_robot_dvrk import StaleData

    try:
        return robot.get_observation()
    except StaleData:
        return None


def test_a_measured_pose_that_jumps_stops_the_stream_and_the_next_command_starts_there(
    make_robot, sim, faults, monkeypatch
):
    """In lockstep at any speed: the stream's second goal is held once sent; the sim, without goals,
    rewinds; the arm is bumped 3 mm (and stays there: lag 0, it does not follow the goals back); once the
    robot reads the bumped pose the stream goes on, and its next goal's check stops it, naming the jump."""
    from lerobot_robot_dvrk import MeasuredJump

    robot = make_robot(**SLOW)
    faults("lag PSM2 0")
    stream, measured2 = robot._stream, robot._link.streams[robot._roles["measured2"]]
    publish, released, sent = stream._publish, threading.Event(), []

    def publish_then_hold(goal, stamp_ns):
        publish(goal, stamp_ns)
        sent.append(goal)
        if len(sent) == 2:  # the stream thread's first goal (the first one goes out with the command)
            assert released.wait(WAIT_S)

    monkeypatch.setattr(stream, "_publish", publish_then_hold)
    rewinds = len(sim.events("rewound"))
    state = state_of(robot.get_observation())
    target = state.copy()
    target[1] += 1.5e-4
    robot.send_action(action(target))
    until(lambda: len(sent) == 2, "second goal")
    held_at = robot._guard.last_measured.copy()  # the measured pose the second goal was held to
    # the sim's rewind (no goal for a while) moves its arm: it comes before the bump, never after it
    until(lambda: len(sim.events("rewound")) > rewinds, "rewind of the sim")
    faults("jump PSM2 3.0")  # the arm bumped mid-segment
    applied_ns = time.time_ns()  # the sim's stamps are on this clock: a later one shows the bumped arm
    until(lambda: measured2.latest.stamp_ns > applied_ns, "the robot reading the bumped arm")
    bumped = measured2.latest.value.copy()
    released.set()
    goals = received(sim, robot)
    assert isinstance(robot._stream.fault, MeasuredJump)
    assert len(goals) == 2 and not np.allclose(goals[-1], target), "the segment went on after the jump"
    jumped = r"jumped (\d+\.\d{3}) mm"
    with pytest.raises(MeasuredJump, match=jumped) as raised:
        robot.get_observation()
    named = float(re.search(jumped, str(raised.value)).group(1))
    assert named == pytest.approx(np.linalg.norm(bumped[:3] - held_at[:3]) * 1e3, abs=1.5e-3), raised.value
    state = state_of(robot.get_observation())
    robot.send_action(action(state))
    np.testing.assert_allclose(received(sim, robot)[len(goals)], state, atol=1e-9)


def test_a_bumped_arm_below_the_refusal_line_gets_goals_within_the_cap_of_where_it_is(
    make_robot, sim, faults
):
    """Bumped 0.9 mm across a segment along y: not a jump, but every goal after it is held to the cap from
    the arm's new pose (the sim's log, checked here and by the fixtures), off the segment's line."""
    from lerobot_robot_dvrk import MeasuredJump

    robot = make_robot(**SLOW)
    state = state_of(robot.get_observation())
    target = state.copy()
    target[1] += 1.5e-4
    robot.send_action(action(target))
    faults("jump PSM2 -0.9")
    goals = received(sim, robot)
    assert not isinstance(robot._stream.fault, MeasuredJump)  # below the refusal line: no jump
    assert any(abs(g[0] - state[0]) > 1e-5 for g in goals)  # held toward the arm, off the segment
    assert goal_problems(sim.goals(robot.connected_ns)) == []


def test_a_lagging_arm_is_servoed_from_where_it_is(make_robot, sim, faults):
    """The arm follows a tenth of the way a period; the commands run ahead (each shortened to the step
    limit from the measured pose), and every goal stays within the cap of the arm as received."""
    robot = make_robot()
    faults("lag PSM2 0.1")
    for _ in range(15):
        state = state_of(robot.get_observation())
        target = state.copy()
        target[0] += 8e-4
        robot.send_action(action(target))
        time.sleep(PERIOD_S)
    assert len(received(sim, robot)) > 15  # every command streamed
    assert goal_problems(sim.goals(robot.connected_ns)) == []


def test_any_exception_stops_the_stream_and_the_next_command_starts_at_the_measured_pose(
    make_robot, sim, monkeypatch
):
    robot = make_robot(**SLOW)
    for where in ("get_observation", "send_action", "the stream"):
        state = state_of(robot.get_observation())
        target = state.copy()
        target[2] += 1.5e-4
        robot.send_action(action(target))  # a 1 s segment under way
        if where == "get_observation":
            with monkeypatch.context() as patch:
                patch.setattr(robot, "_read_camera", _raise)
                with pytest.raises(ConnectionResetError):
                    robot.get_observation()
        elif where == "send_action":
            with monkeypatch.context() as patch:
                patch.setattr(robot._guard, "check", _raise)
                with pytest.raises(ConnectionResetError):
                    robot.send_action(action(target))
        else:
            with monkeypatch.context() as patch:
                patch.setattr(robot._stream, "_publish", _raise)
                until(lambda: robot._stream.fault, "fault of the stream")
            with pytest.raises(Exception, match="ConnectionResetError"):
                robot.get_observation()
        goals = received(sim, robot)
        assert robot._stream.goals_sent == len(goals), where
        assert not np.allclose(goals[-1], target), f"{where}: the segment ran to its end"
        state = state_of(robot.get_observation())
        robot.send_action(action(state))
        np.testing.assert_allclose(received(sim, robot)[len(goals)], state, atol=1e-9, err_msg=where)


def _raise(*args, **kwargs):
    raise ConnectionResetError("injected")


def test_nothing_is_sent_after_disconnect(make_robot, sim):
    robot = make_robot(**SLOW)
    state = state_of(robot.get_observation())
    target = state.copy()
    target[0] += 1e-4
    robot.send_action(action(target))  # a 1 s segment under way
    stream = robot._stream
    until(lambda: stream.goals_sent >= 5, "goals of the segment")
    robot.disconnect()
    sent = stream.goals_sent
    arrived(sim, robot)
    # a stream still going would reach its command a segment (1 s) later; none of it arrives
    time.sleep(1.2)
    goals = sim.goals(robot.connected_ns)
    assert len(goals) == sent, f"{len(goals) - sent} goal(s) received after disconnect"
    assert not np.allclose(goals[-1]["pose"], target)


def test_ctrl_c_stops_the_segment_under_way_and_later_calls_raise_interrupted(make_robot, sim):
    """SIGINT early in a 1 s segment: no goal is sent after the robot's own SIGINT step ran, so the
    segment never reaches its command; the KeyboardInterrupt comes out of the robot's next call (not
    wherever the main thread was), and every call after it raises Interrupted."""
    from lerobot_robot_dvrk import Interrupted

    robot = make_robot(**SLOW)
    state = state_of(robot.get_observation())
    target = state.copy()
    target[0] += 1.5e-4
    robot.send_action(action(target))
    stream = robot._stream
    until(lambda: stream.goals_sent >= 5, "goals of the segment")
    # Python's own handler under the robot's, as in a program started by hand (a background job's
    # SIGINT is ignored)
    robots = signal.signal(signal.SIGINT, signal.default_int_handler)
    robot._sigint.install()
    try:
        os.kill(os.getpid(), signal.SIGINT)
        until(lambda: stream.interrupted, "the SIGINT step")
    except KeyboardInterrupt:
        pytest.fail("the first Ctrl-C raised where the main thread was, not at the robot's next call")
    finally:
        signal.signal(signal.SIGINT, robots)
    sent = stream.goals_sent
    time.sleep(1.2)  # the rest of the segment, were it still going
    goals = sim.goals(robot.connected_ns)
    # at most the goal being published when the signal came; nothing of the rest of the segment
    assert stream.goals_sent <= sent + 1 and len(goals) <= sent + 1
    assert not np.allclose(goals[-1]["pose"], target), "the segment ran to its end"
    with pytest.raises(KeyboardInterrupt, match="Ctrl-C"):
        robot.get_observation()
    with pytest.raises(Interrupted, match="Ctrl-C"):
        robot.get_observation()
    with pytest.raises(Interrupted, match="Ctrl-C"):
        robot.send_action(action(state))
    assert stream.goals_sent <= sent + 1
