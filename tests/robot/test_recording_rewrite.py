"""A dvrk recording rewritten with the release's features: equal features, the trial's values back.

The recording is made by LeRobot's own recording path from the robot's own features (no ROS), holding
two converted episodes: rewritten, it must have exactly the conversion's features, and every value a
live robot has must be the conversion's.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers.robot_recording import record_trials_offline, trial_rows

from lerobot_dvrk.core.schema import NOT_A_TRIAL, RELEASE_ONLY, SOURCE_TRIAL
from lerobot_robot_dvrk.features import ACTION_KEYS, observed_features, state_keys
from lerobot_robot_dvrk.recording.check import check_rewritten, features_differences
from lerobot_robot_dvrk.recording.rewrite import RecordingError, episode_vectors, rewrite_recording

LIVE = (
    "observation.state",
    "action",
    "observation.arm2.setpoint",
    "observation.arm1.pose",
    "observation.arm1.setpoint",
    "observation.setpoint_valid",
    "observation.arm1.joints",
    "observation.arm2.joints",
)
"""What a live robot observes (and the action), recorded as it is."""
COMPUTED = (
    "observation.arm1.pose_matrix",
    "observation.arm2.pose_matrix",
    "command.arm2.pose_matrix",
)
"""Computed from the poses: equal to the recorded matrices up to float32 and their tiny non-orthonormality."""


@pytest.fixture(scope="module")
def rewritten(synthetic_dataset, tmp_path_factory):
    base = tmp_path_factory.mktemp("recording")
    recording = record_trials_offline(synthetic_dataset, [0, 1], base / "recording")
    return recording, rewrite_recording(recording, base / "rewritten").root


def test_the_rewritten_recording_has_exactly_the_conversions_features(rewritten, synthetic_dataset):
    _, root = rewritten
    mine = json.loads((root / "meta" / "info.json").read_text())["features"]
    conversion = json.loads((synthetic_dataset / "meta" / "info.json").read_text())["features"]
    assert features_differences(mine, conversion) == []
    for key, feature in conversion.items():
        if feature["dtype"] == "video":
            same = {k: v for k, v in feature["info"].items() if not k.startswith("video.") or k in KEEP}
            assert {k: mine[key]["info"].get(k) for k in same} == same, key
    assert check_rewritten(root) == []


KEEP = {"video.height", "video.width", "video.codec", "video.pix_fmt", "video.fps", "video.channels"}


@pytest.mark.parametrize("episode", [0, 1])
def test_every_value_a_live_robot_has_is_the_trials(rewritten, synthetic_dataset, episode):
    _, root = rewritten
    mine, trial = trial_rows(root, episode), trial_rows(synthetic_dataset, episode)
    for key in LIVE:
        np.testing.assert_array_equal(mine[key], trial[key], err_msg=key)
    for key in COMPUTED:
        np.testing.assert_allclose(mine[key], trial[key], atol=2e-6, err_msg=key)
    # arm 1's command for t+1 is its setpoint at t+1, as the release defines the setpoint
    np.testing.assert_array_equal(mine["command.arm1.pose"][:-1], trial["command.arm1.pose"][:-1])
    np.testing.assert_array_equal(mine["command.arm1.pose"][-1], mine["observation.arm1.setpoint"][-1])
    for key in RELEASE_ONLY:
        assert not mine[key].any(), key
    assert set(mine[SOURCE_TRIAL].reshape(-1).tolist()) == {NOT_A_TRIAL}


def test_a_quaternion_recorded_with_the_other_sign_comes_back_in_the_releases_convention(
    rewritten, synthetic_dataset
):
    trial = trial_rows(synthetic_dataset, 0)
    state = np.concatenate([trial[k] for k in observed_features(with_joints=True)], axis=1)
    state[::2, 3:7] *= -1  # a dVRK may publish either sign
    action = trial["action"].copy()
    action[1::2, 3:] *= -1
    vectors = episode_vectors(state, state_keys(with_joints=True), action, list(ACTION_KEYS))
    np.testing.assert_allclose(vectors["observation.state"], trial["observation.state"], atol=1e-7)
    np.testing.assert_allclose(vectors["action"], trial["action"], atol=1e-7)


def test_not_a_dvrk_recording_is_refused(rewritten, synthetic_dataset, tmp_path):
    recording, root = rewritten
    with pytest.raises(RecordingError, match="already has the release's features"):
        rewrite_recording(synthetic_dataset, tmp_path / "again")
    with pytest.raises(RecordingError, match="exists"):
        rewrite_recording(recording, root)
    assert not (tmp_path / "again").exists()
