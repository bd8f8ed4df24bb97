"""The in-process closed loop: the sim's follow model steps arm 2, every command through the robot's guard."""

from __future__ import annotations

import numpy as np
import pytest

from lerobot_dvrk.core.schema import SETPOINT, SETPOINT_VALID, STATE
from lerobot_dvrk.evaluation.closed_loop_controllers import (
    CLOSED_LOOP_BASELINES,
    PolicyController,
    baseline_controller,
)
from lerobot_dvrk.evaluation.closed_loop_runner import run_closed_loop
from lerobot_dvrk.evaluation.replay_data import ReplayDataset
from lerobot_robot_dvrk.sim.arm_model import FollowModel

TRIAL = 2


@pytest.fixture(scope="module")
def data(synthetic_dataset) -> ReplayDataset:
    return ReplayDataset(synthetic_dataset)


class Offset:
    """Commands the measured pose moved by `offset_m` along x, and keeps what it observed."""

    image_keys = ()

    def __init__(self, offset_m: float):
        self.offset_m = offset_m
        self.observations: list[dict] = []

    def reset(self, episode):
        self.observations = []

    def act(self, observation):
        self.observations.append({k: np.array(v) for k, v in observation.items()})
        command = np.asarray(observation[STATE], dtype=np.float64).copy()
        command[0] += self.offset_m
        return command


def test_the_recorded_commands_give_the_recorded_path_back(data):
    result = run_closed_loop(baseline_controller("recorded"), data, TRIAL)
    assert len(result.states) == data.length(TRIAL)
    assert result.metrics["distance_max_mm"] < 1e-4  # float32 data, the guard at its 0.2 mm limit
    assert result.metrics["AvgPE_mm"] == 0.0
    assert result.metrics["refused"] == 0 and result.metrics["shortened"] == 0
    assert result.metrics["progress"] == pytest.approx(1.0, abs=1e-6)
    assert result.metrics["start_s"] == result.metrics["recorded_start_s"]


def test_hold_moves_the_arm_by_the_recorded_disturbance_only(data):
    episode = data.load(TRIAL)
    model = FollowModel.fit(episode.states, episode.commands)
    result = run_closed_loop(baseline_controller("hold"), data, TRIAL)
    # what the arm got: its measured pose, as the float32 observation holds it
    np.testing.assert_allclose(result.sent[:, :3], result.states[:, :3], rtol=0, atol=1e-8)
    moved = np.diff(result.states[:, :3], axis=0)
    np.testing.assert_allclose(moved, model.residual_position[: len(moved)], rtol=0, atol=1e-8)
    assert result.metrics["distance_end_mm"] > 1.0  # the synthetic trial moves several mm; hold does not


def test_every_command_passes_the_guard_shortened_or_refused(data):
    far = Offset(0.5e-3)  # over the 0.2 mm per-step limit, under the 1 mm refusal line: shortened
    result = run_closed_loop(far, data, TRIAL)
    assert result.shortened.all() and not result.refused.any()
    step = np.linalg.norm(result.sent[:, :3] - result.states[:, :3], axis=1)
    np.testing.assert_allclose(step, 2e-4, rtol=1e-9)
    # from the second sample on the policy sees the shortened command as arm 2's setpoint
    setpoints = np.array([o[SETPOINT] for o in far.observations[1:]], dtype=np.float64)
    np.testing.assert_allclose(setpoints, result.sent[:-1], atol=1e-7)
    assert far.observations[0][SETPOINT_VALID][0] == 0.0 and far.observations[1][SETPOINT_VALID][0] == 1.0

    jump = Offset(2e-3)  # beyond the refusal line: nothing sent, the arm keeps its last goal
    result = run_closed_loop(jump, data, TRIAL)
    assert result.refused.all() and np.isnan(result.sent).all()
    assert result.metrics["refused"] == data.length(TRIAL)
    assert all(o[SETPOINT_VALID][0] == 0.0 for o in jump.observations)


def test_the_closed_loop_is_deterministic(data):
    runs = [run_closed_loop(baseline_controller("repeat_last_step"), data, TRIAL) for _ in range(2)]
    np.testing.assert_array_equal(runs[0].states, runs[1].states)
    np.testing.assert_array_equal(runs[0].commands, runs[1].commands)
    assert runs[0].metrics == runs[1].metrics


@pytest.mark.parametrize("name", CLOSED_LOOP_BASELINES)
def test_each_baseline_runs_a_whole_trial(data, name):
    result = run_closed_loop(baseline_controller(name), data, TRIAL)
    assert np.isfinite(result.states).all() and result.metrics["refused"] == 0


def test_a_trained_policy_drives_the_trial_through_its_processors(data, lstm_checkpoint):
    policy = PolicyController.from_pretrained(lstm_checkpoint)
    result = run_closed_loop(policy, data, TRIAL)
    assert np.isfinite(result.commands).all()
    assert result.metrics["n_steps"] == data.length(TRIAL)
    assert result.controller_s > 0
    again = run_closed_loop(policy, data, TRIAL)
    np.testing.assert_array_equal(result.states, again.states)  # reset() between trials
