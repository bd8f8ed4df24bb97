"""The simulated dVRK without ROS: arm 2 follows as the trial shows, the trial plays in step with the
robot, the MTM leads the frames."""

from __future__ import annotations

import numpy as np
import pytest

from lerobot_robot_dvrk.sim.arm_model import FollowModel
from lerobot_robot_dvrk.sim.simulator import Simulator
from lerobot_robot_dvrk.sim.timeline import ENDED, PLAYING, WAITING, Timeline
from lerobot_robot_dvrk.sim.trial import SimTrial


def recorded_trial(n: int = 30, gain: float = 0.6, seed: int = 0) -> SimTrial:
    """A trial whose arm 2 followed its commands with `gain` a sample, plus a disturbance."""
    rng = np.random.default_rng(seed)
    q = np.array([0.1, -0.2, 0.05, 0.97])
    q /= np.linalg.norm(q)
    commands = np.zeros((n, 7))
    states = np.zeros((n, 7))
    states[0] = [-0.024, 0.080, -0.186, *q]
    for t in range(n):
        commands[t] = states[t]
        commands[t, 0] += 2e-4
        if t + 1 < n:
            states[t + 1] = states[t]
            states[t + 1, :3] += gain * (commands[t, :3] - states[t, :3]) + rng.normal(0, 2e-5, 3)
    zeros = np.zeros((n, 6))
    frames = {"p1_left": np.zeros((n, 2, 2, 3), dtype=np.uint8)}
    return SimTrial(1, 0, states, commands, states.copy(), commands.copy(), zeros, zeros, frames)


def test_the_follow_gain_is_the_recorded_one_and_the_recorded_poses_come_back():
    trial = recorded_trial()
    model = FollowModel.fit(trial.arm2, trial.arm2_command)
    assert model.gain == pytest.approx(0.6, abs=0.05)
    measured = trial.arm2[0].copy()
    for t in range(len(trial) - 1):
        measured = model.answer(measured, trial.arm2_command[t], sample=t)
        np.testing.assert_allclose(measured, trial.arm2[t + 1], atol=1e-12)


def test_without_the_trial_playing_the_arm_only_lags_its_command():
    trial = recorded_trial()
    model = FollowModel.fit(trial.arm2, trial.arm2_command)
    command = trial.arm2[0].copy()
    command[0] += 1e-3
    measured = model.answer(trial.arm2[0], command, sample=None)
    assert measured[0] - trial.arm2[0, 0] == pytest.approx(model.gain * 1e-3, rel=1e-9)


def test_the_sim_answers_a_streamed_command_once_its_goals_are_in():
    """The goals of one command (one stamp) ramp to its target; the arm answers the target, as the
    recorded arm answered each command, so that replaying the trial's commands gives its poses back."""
    trial = recorded_trial()
    sim = Simulator(trial, fps=25)
    t = 0.0
    for k in range(5):
        start, target = sim.setpoint2.copy(), trial.arm2_command[k]
        for j in range(1, 11):  # a 20 ms segment of 2 ms goals, one stamp
            sim.command(start + (target - start) * j / 10, now=t, stamp_ns=k + 1)
            t += 0.002
        for _ in range(3):
            sim.tick(t)
            t += 0.01
        np.testing.assert_allclose(sim.measured2, trial.arm2[k + 1], atol=1e-12)
        assert sim.timeline.sample == k + 1


def test_the_trial_waits_for_the_robot_and_shows_each_sample_once():
    timeline = Timeline(length=3, restart_after_s=0.25, quiet_s=0.01)
    assert timeline.tick(0.0) == [] and timeline.state == WAITING
    assert timeline.command(0.005, stamp_ns=1) is True and timeline.state == PLAYING
    assert timeline.mtm_sample == 1 and timeline.sample == 0  # the MTM leads the frames
    timeline.command(0.007, stamp_ns=1)  # more goals of the same command
    assert timeline.tick(0.010) == []  # goals still coming in
    assert timeline.tick(0.020) == ["advanced"] and timeline.sample == 1
    timeline.command(0.012, stamp_ns=1)  # the rest of that command's goals: not an answer to sample 1
    assert timeline.tick(0.020) == [] and timeline.sample == 1
    assert timeline.tick(0.090) == [] and timeline.sample == 1  # unanswered: holds, never skips
    timeline.command(0.095, stamp_ns=2)
    assert timeline.tick(0.110) == ["advanced"] and timeline.sample == 2
    timeline.command(0.135, stamp_ns=3)
    assert timeline.tick(0.150) == ["ended"] and timeline.state == ENDED
    timeline.command(0.200, stamp_ns=4)  # a robot still commanding keeps the last sample
    assert timeline.tick(0.400) == []
    assert timeline.tick(0.460) == ["rewound"] and (timeline.state, timeline.sample) == (WAITING, 0)


def test_a_trial_the_robot_stopped_answering_rewinds():
    timeline = Timeline(length=5, restart_after_s=0.25, quiet_s=0.01)
    timeline.command(0.0, stamp_ns=1)
    timeline.tick(0.02)
    assert timeline.tick(0.20) == [] and timeline.state == PLAYING
    assert timeline.tick(0.26) == ["rewound"] and timeline.state == WAITING


def test_the_simulator_caps_arm_2s_setpoint_and_rewinds_it():
    trial = recorded_trial()
    sim = Simulator(trial, fps=25, restart_after_s=0.25, cap_m=2e-4)
    far = trial.arm2[0].copy()
    far[1] += 1e-3
    sim.command(far, now=0.0, stamp_ns=1)
    assert sim.capped == 1
    assert np.linalg.norm(sim.setpoint2[:3] - trial.arm2[0, :3]) == pytest.approx(2e-4)
    shots = [sim.tick(0.01 * i) for i in range(8)]
    # sample 0 re-sent, then sample 1 shown new a tick after the answer, then re-sent by the camera clock
    shown = [(s.sample, s.new_frame) for s in shots if s.camera_tick or s.new_frame]
    assert shown == [(0, False), (1, True), (1, False)]
    assert shots[0].mtm.tolist() == trial.arm2_command[1].tolist()  # the MTM already leads
    assert shots[0].measured1.tolist() == trial.arm1[1].tolist()  # arm 1 too: the frames follow
    for i in range(8, 40):
        sim.tick(0.01 * i)
    assert sim.timeline.state == WAITING  # no command since: rewound, arm 2 back at the trial's start
    np.testing.assert_array_equal(sim.measured2, trial.arm2[0])
