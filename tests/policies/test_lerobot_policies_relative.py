"""Relative pose actions (lerobot_policy_dvrk.processor_relative_actions) and the extra state step, on
the synthetic conversion's recorded commands and states: the round trip, the frames, the anchor a chunk
is served from, the motions' statistics, and the robot's guard on what the pair gives back."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from helpers.lerobot_cli import REPO_ID
from scipy.spatial.transform import Rotation

from lerobot_dvrk.core.lerobot_compat.datasets import LeRobotDataset
from lerobot_dvrk.core.lerobot_compat.policies import OBS_ENV_STATE, TransitionKey
from lerobot_dvrk.core.schema import ACTION, ARM1_POSE, ENVIRONMENT_STATE, SETPOINT, STATE
from lerobot_policy_dvrk.processor_extra_state import ExtraStateStep, extra_state_stats
from lerobot_policy_dvrk.processor_relative_actions import (
    AbsolutePoseActionsStep,
    RelativePoseActionsStep,
    relative_action_stats,
)
from lerobot_policy_dvrk.relative_poses import to_relative
from lerobot_robot_dvrk.safety import CommandGuard, DvrkSafetyConfig

FRAMES = ("base", "tool")


@pytest.fixture(scope="module")
def recorded(synthetic_dataset) -> dict[str, np.ndarray]:
    """Every frame's state, command, setpoint, arm 1 pose and episode of the synthetic conversion."""
    rows = LeRobotDataset(REPO_ID, root=synthetic_dataset).hf_dataset.with_format("numpy")[:]
    keys = (STATE, ACTION, SETPOINT, ARM1_POSE, "episode_index")
    return {k: np.asarray(rows[k], dtype=np.float32 if k != "episode_index" else np.int64) for k in keys}


def pair(frame: str, n_action_steps: int = 1) -> tuple[RelativePoseActionsStep, AbsolutePoseActionsStep]:
    relative = RelativePoseActionsStep(frame=frame, n_action_steps=n_action_steps)
    return relative, AbsolutePoseActionsStep(relative_step=relative)


def transition(state: torch.Tensor, action: torch.Tensor | None = None) -> dict:
    return {TransitionKey.OBSERVATION: {STATE: state}, TransitionKey.ACTION: action}


def same_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Largest component difference of two quaternion arrays, sign-invariant."""
    return np.minimum(np.abs(a - b), np.abs(a + b)).max()


@pytest.mark.parametrize("frame", FRAMES)
def test_absolute_to_relative_to_absolute_gives_the_command_back_in_float32(recorded, frame):
    state, action = torch.from_numpy(recorded[STATE]), torch.from_numpy(recorded[ACTION])
    relative, absolute = pair(frame)
    motions = relative(transition(state, action))[TransitionKey.ACTION]
    assert motions.dtype == torch.float32
    back = absolute({TransitionKey.ACTION: motions})[TransitionKey.ACTION].numpy()
    ulp = np.finfo(np.float32).eps
    np.testing.assert_allclose(back[:, :3], recorded[ACTION][:, :3], rtol=0, atol=2 * ulp * 0.25)
    assert same_rotation(back[:, 3:], recorded[ACTION][:, 3:]) < 4 * ulp
    # The motions are small and centred on "no motion": what a relative policy learns.
    assert np.abs(motions[:, :3].numpy()).max() < 1e-3 and motions[:, 6].min() > 0.999


def test_a_chunk_is_converted_from_the_newest_state_of_a_window(recorded):
    state = torch.from_numpy(recorded[STATE][:6]).reshape(2, 3, 7)  # two items, windows of 3 frames
    chunk = torch.from_numpy(recorded[ACTION][:8]).reshape(2, 4, 7)
    relative, _ = pair("tool")
    motions = relative(transition(state, chunk))[TransitionKey.ACTION]
    for item in range(2):
        expected = to_relative(chunk[item], state[item, -1].expand(4, 7), "tool")
        torch.testing.assert_close(motions[item], expected)


def test_the_tool_frame_motion_does_not_change_when_the_whole_scene_is_rotated(recorded):
    """The base frame's motion is the motion as the base sees it; the tool frame's, as the instrument does."""
    state, action = (torch.from_numpy(recorded[k][:50]).double() for k in (STATE, ACTION))
    turn = Rotation.from_euler("xyz", [0.3, -0.2, 0.5])

    def rotated(poses: torch.Tensor) -> torch.Tensor:
        positions = turn.apply(poses[:, :3].numpy())
        quaternions = (turn * Rotation.from_quat(poses[:, 3:].numpy())).as_quat()
        return torch.from_numpy(np.concatenate([positions, quaternions], axis=1))

    tool, tool_turned = (
        to_relative(a, s, "tool") for a, s in ((action, state), (rotated(action), rotated(state)))
    )
    base, base_turned = (
        to_relative(a, s, "base") for a, s in ((action, state), (rotated(action), rotated(state)))
    )
    np.testing.assert_allclose(tool_turned[:, :3], tool[:, :3], atol=1e-12)
    assert same_rotation(tool_turned[:, 3:].numpy(), tool[:, 3:].numpy()) < 1e-12
    assert (base_turned[:, :3] - base[:, :3]).abs().max() > 1e-6  # moved with the scene


def test_the_anchor_is_held_while_the_policy_serves_a_chunk_predicted_from_it(recorded):
    states = torch.from_numpy(recorded[STATE][:4])
    relative, absolute = pair("base", n_action_steps=3)
    queued = [0]
    relative.bind_action_queue(lambda: queued[0])
    motion = torch.tensor([[1e-4, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]])
    served = []
    for t in range(4):
        relative(transition(states[t : t + 1]))
        served.append(absolute({TransitionKey.ACTION: motion})[TransitionKey.ACTION][0, :3])
        queued[0] = 2 - t % 3  # a chunk of 3 predicted at t = 0, the next at t = 3
    for t, anchor in ((0, 0), (1, 0), (2, 0), (3, 3)):
        torch.testing.assert_close(served[t], states[anchor, :3] + motion[0, :3])


def test_a_chunking_policy_without_a_held_anchor_is_refused_and_an_unpaired_step_too(recorded):
    state = torch.from_numpy(recorded[STATE][:1])
    motion = torch.tensor([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]])
    relative, absolute = pair("tool", n_action_steps=5)
    relative(transition(state))
    with pytest.raises(RuntimeError, match="serves 5 actions a prediction.*bind_chunk_anchor"):
        absolute({TransitionKey.ACTION: motion})
    with pytest.raises(RuntimeError, match="not paired"):
        AbsolutePoseActionsStep()({TransitionKey.ACTION: motion})
    with pytest.raises(ValueError, match="frame must be one of"):
        RelativePoseActionsStep(frame="camera")


@pytest.mark.parametrize("frame", FRAMES)
def test_the_commands_the_pair_gives_back_pass_the_robots_guard_unchanged(recorded, frame):
    """What a relative policy sends for the recorded motions: the guard refuses none and sends each as
    it is, to float32 precision. (The teleoperation capped each step at exactly the guard's 0.2 mm;
    stored in float32, a capped command lies up to one float32 step of a position beyond it, and the
    guard shortens the recorded command and the pair's alike by that much.)"""
    state, action = torch.from_numpy(recorded[STATE]), torch.from_numpy(recorded[ACTION])
    relative, absolute = pair(frame)
    guard, recorded_guard = CommandGuard(DvrkSafetyConfig()), CommandGuard(DvrkSafetyConfig())
    float32_position = np.spacing(np.float32(0.25))
    for t in range(len(state)):
        motion = relative(transition(state[t : t + 1], action[t : t + 1]))[TransitionKey.ACTION]
        command = absolute({TransitionKey.ACTION: motion})[TransitionKey.ACTION][0].double().numpy()
        measured = state[t].double().numpy()
        checked = guard.check(command, measured)
        as_recorded = recorded_guard.check(action[t].double().numpy(), measured)
        assert checked.shortened == as_recorded.shortened, t
        np.testing.assert_allclose(checked.pose[:3], command[:3], rtol=0, atol=float32_position)
        np.testing.assert_allclose(checked.pose[3:], command[3:], rtol=0, atol=1e-7)


def test_the_motions_statistics_cover_every_chunk_offset_within_the_episode(recorded):
    offsets = [0, 1, 2]
    stats = relative_action_stats(
        recorded[STATE], recorded[ACTION], recorded["episode_index"], offsets, "base", ["q01", "q99"]
    )
    expected = []
    for episode in np.unique(recorded["episode_index"]):
        rows = np.flatnonzero(recorded["episode_index"] == episode)
        for t in range(len(rows)):
            for k in offsets:
                later = rows[min(t + k, len(rows) - 1)]  # a chunk past the episode's end repeats its last
                expected.append(recorded[ACTION][later, :3].astype(np.float64) - recorded[STATE][rows[t], :3])
    expected = np.asarray(expected)
    assert stats["count"][0] == len(expected) == 3 * len(recorded[STATE])
    np.testing.assert_allclose(stats["mean"][:3], expected.mean(axis=0), atol=1e-9)
    np.testing.assert_allclose(stats["std"][:3], expected.std(axis=0), rtol=1e-4)
    assert np.all(stats["q01"] <= stats["mean"]) and np.all(stats["mean"] <= stats["q99"])


def test_the_extra_state_is_the_chosen_vectors_from_the_observation_or_the_replay_envs_packed_one(recorded):
    setpoint, arm1 = (torch.from_numpy(recorded[k][:2]) for k in (SETPOINT, ARM1_POSE))
    step = ExtraStateStep(keys=[SETPOINT, ARM1_POSE])
    out = step.observation({STATE: torch.zeros(2, 7), SETPOINT: setpoint, ARM1_POSE: arm1})
    torch.testing.assert_close(out[OBS_ENV_STATE], torch.cat([setpoint, arm1], dim=-1))
    widths = dict(ENVIRONMENT_STATE)
    packed = torch.cat([torch.full((2, widths[k]), float(i)) for i, k in enumerate(widths)], dim=-1)
    packed[:, :7], packed[:, 8:15] = setpoint, arm1  # the layout of schema.ENVIRONMENT_STATE
    out = step.observation({STATE: torch.zeros(2, 7), OBS_ENV_STATE: packed})
    torch.testing.assert_close(out[OBS_ENV_STATE], torch.cat([setpoint, arm1], dim=-1))
    with pytest.raises(KeyError, match="observation.arm1.pose"):
        step.observation({STATE: torch.zeros(2, 7), SETPOINT: setpoint})
    stats = {
        SETPOINT: {"mean": np.ones(7), "std": np.ones(7)},
        ARM1_POSE: {"mean": np.zeros(7), "std": np.ones(7)},
    }
    assert extra_state_stats(stats, [SETPOINT, ARM1_POSE])["mean"].tolist() == [1.0] * 7 + [0.0] * 7
