"""The dvrk_mtm teleoperator against the simulated dVRK: the mappings, engaging, the clutch, a stalled MTM,
an MTM far from PSM2; with the dvrk robot in this process where the arm's goals are what is asserted.

The sim moves the MTM and presses the clutch on request (`move`, `clutch` on its fault topic): the
operator's hand. Waiting is on what arrived (a command that moved, the sim's log), never on a sleep.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers.ros import SimOperator, checked_sim, requires_ros, state_of, until
from scipy.spatial.transform import Rotation

pytestmark = requires_ros

LIMITS = {"max_data_age_s": 2.0, "max_camera_age_s": 2.0, "action_timeout_periods": 50.0}
QUARTER_TURN_Z = [0.0, 0.0, 0.0, 0.0, 0.0, float(np.sin(np.pi / 4)), float(np.cos(np.pi / 4))]
"""An MTM base turned 90 degrees about z from PSM2's: its x is PSM2's y."""


@pytest.fixture(scope="module")
def sim(synthetic_dataset, tmp_path_factory):
    with checked_sim(synthetic_dataset, 0, tmp_path_factory.mktemp("sim")) as process:
        yield process


@pytest.fixture
def operator(sim, monkeypatch):
    """The sim's operator: `operator("move MTMR 10 0 0")`, applied when this returns."""
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    hand = SimOperator(sim)
    yield hand
    hand.close()


@pytest.fixture
def connect(sim):
    """Connects a dvrk_mtm (and a dvrk robot) on the sim's domain; both disconnected at the end."""
    from lerobot_robot_dvrk import Dvrk, DvrkConfig, DvrkSafetyConfig
    from lerobot_teleoperator_dvrk import DvrkMtm, DvrkMtmConfig

    made = []

    def teleop(**config):
        device = DvrkMtm(DvrkMtmConfig(domain_id=sim.domain, max_data_age_s=0.5, **config))
        device.connect()
        made.append(device)
        return device

    def robot():
        device = Dvrk(DvrkConfig(domain_id=sim.domain, safety=DvrkSafetyConfig(**LIMITS)))
        device.connect()
        made.append(device)
        return device

    yield teleop, robot
    for device in made:
        if device.is_connected:
            device.disconnect()


def pose(action: dict) -> np.ndarray:
    from lerobot_robot_dvrk.features import action_pose

    return action_pose(action)


def moved_by(teleop, reference: np.ndarray, at_least_m: float) -> np.ndarray:
    """The teleoperator's next command at least `at_least_m` from `reference` (the MTM's move arrived)."""

    def moved():
        command = pose(teleop.get_action())
        return [command] if np.linalg.norm(command[:3] - reference[:3]) >= at_least_m else None

    return until(moved, "command moved by the MTM")[0]


def test_the_relative_mapping_scales_and_registers_the_mtm_motion_and_engaging_moves_nothing(
    connect, operator
):
    teleop_of, _ = connect
    teleop = teleop_of(mapping="relative", scale=0.2, registration=QUARTER_TURN_Z)
    follower = teleop._link.streams[teleop._link.follower].fresh(0.5).value
    engaged = pose(teleop.get_action())
    np.testing.assert_allclose(engaged, follower, atol=1e-12)  # engaging: the arm's own pose
    operator("move MTMR 10 0 0")  # 10 mm along the MTM's x
    command = moved_by(teleop, engaged, 1e-3)
    np.testing.assert_allclose(command[:3] - engaged[:3], [0.0, 2e-3, 0.0], atol=1e-9)  # 2 mm along y
    assert Rotation.from_quat(command[3:]).approx_equal(Rotation.from_quat(engaged[3:]))


def test_the_absolute_mapping_scales_and_registers_the_mtm_pose():
    from lerobot_teleoperator_dvrk.mapping import MtmMapping

    mtm = np.array([0.01, 0.02, -0.03, 0.0, 0.0, 0.0, 1.0])
    command = MtmMapping("absolute", 0.5, [0.001, 0.0, 0.0, *QUARTER_TURN_Z[3:]])(mtm)
    np.testing.assert_allclose(command[:3], [0.001 - 0.01, 0.005, -0.015], atol=1e-12)
    np.testing.assert_allclose(command[3:], QUARTER_TURN_Z[3:], atol=1e-12)
    np.testing.assert_array_equal(MtmMapping("absolute", 1.0, [0, 0, 0, 0, 0, 0, 1])(mtm), mtm)


def test_the_clutch_holds_the_arms_measured_pose_and_releasing_moves_nothing(connect, operator, sim):
    teleop_of, robot_of = connect
    teleop, robot = teleop_of(mapping="relative", scale=0.2), robot_of()

    def tick() -> tuple[np.ndarray, np.ndarray]:
        state = state_of(robot.get_observation())
        command = pose(teleop.get_action())
        robot.send_action(teleop.get_action())
        return state, command

    state, command = tick()
    np.testing.assert_allclose(command[:3], state[:3], atol=1e-4)  # engaging moves nothing
    operator("move MTMR 4 0 0")  # the operator asks 0.8 mm ahead: each command shortened to 0.2 mm
    until(lambda: np.linalg.norm(tick()[1][:3] - state[:3]) > 6e-4, "command 0.8 mm ahead")
    operator("clutch on")
    until(lambda: teleop._clutch_pressed(), "clutch pressed")
    for _ in range(10):  # held where the arm is, not at the last request 0.8 mm ahead
        state, command = tick()
        assert np.linalg.norm(command[:3] - state[:3]) < 1e-4
    operator("move MTMR 4 0 0")  # the hand moves on while clutched: nothing follows
    operator("clutch off")
    until(lambda: not teleop._clutch_pressed(), "clutch released")
    state, command = tick()
    assert np.linalg.norm(command[:3] - state[:3]) < 1e-4  # re-anchored where the arm is: no jump


def test_a_stalled_mtm_stops_the_arm(connect, operator, sim):
    from lerobot_robot_dvrk import StaleData

    teleop_of, robot_of = connect
    teleop, robot = teleop_of(), robot_of()
    robot.get_observation()
    robot.send_action(teleop.get_action())
    operator("freeze MTMR/measured_cp")
    with pytest.raises(StaleData, match=r"MTMR/measured_cp .*no new data"):
        for _ in range(1000):  # as lerobot-record's loop: observe, ask, send, until the MTM is stale
            robot.get_observation()
            robot.send_action(teleop.get_action())
    stream = robot._stream
    until(lambda: not stream.streaming, "end of the segment under way")
    sent = stream.goals_sent
    until(lambda: len(sim.goals()) and np.array_equal(sim.goals()[-1]["pose"], stream.last_sent), "last goal")
    assert stream.goals_sent == sent  # the arm holds its last goal: nothing after the segment


def test_the_absolute_mapping_on_an_mtm_far_from_the_arm_is_refused_and_nothing_is_sent(connect, operator):
    from lerobot_robot_dvrk import CommandRefused

    teleop_of, robot_of = connect
    teleop, robot = teleop_of(), robot_of()
    state = state_of(robot.get_observation())
    operator("move MTMR 5 0 0")
    far = moved_by(teleop, state, 4e-3)
    assert np.linalg.norm(far[:3] - state[:3]) > 4e-3
    with pytest.raises(CommandRefused, match="mm from the measured position: refused above 1 mm"):
        robot.send_action(teleop.get_action())
    assert robot._stream.goals_sent == 0
