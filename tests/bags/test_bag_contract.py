"""The dataset contract on bags, checked on the episodes as built before encoding: an observation at t
depends on no sample after t, and a bag recorded at the trial's own rate converts to the trial's
vectors (the release's meaning of state, setpoints and commands)."""

from __future__ import annotations

import numpy as np
from helpers.bags import IMAGE, NS, bag_path, trial_recording, with_stream, write_bag

from lerobot_dvrk.core.schema import (
    ACTION,
    ARM1_POSE,
    ARM1_SETPOINT,
    SETPOINT,
    STATE,
    TARGET_EXTRA_ROWS,
)
from lerobot_dvrk_conversion.bags.convert import check_bags
from lerobot_dvrk_conversion.bags.settings import BagSettings
from lerobot_dvrk_conversion.calibration import read_calibration
from lerobot_dvrk_conversion.episode import episode_vectors
from lerobot_dvrk_conversion.robot_log import read_robot_log


def _checked(folder):
    checked = check_bags(folder, BagSettings(), workers=1)
    assert checked.bad == []
    return checked.inspected[0]


def _perturbed_after(recording, cut_ns: int):
    """The same recording, every value stamped after `cut_ns` replaced by another."""
    for name, stream in recording.streams.items():
        late = stream.stamps_ns > cut_ns
        if stream.msgtype == IMAGE:
            values = [255 - v if is_late else v for v, is_late in zip(stream.values, late, strict=True)]
        else:
            values = np.array(stream.values, dtype=np.float64)
            values[late, :3] += 0.01
            if values.shape[1] == 7:
                values[late, 3:] = np.roll(values[late, 3:], 1, axis=1)
        recording = with_stream(recording, name, values=values)
    return recording


def test_observations_at_t_depend_on_no_sample_after_t(recordings, tmp_path):
    recording = recordings[1, False]
    original = write_bag(bag_path(tmp_path / "a", "run", "sqlite3"), "sqlite3", recording.bag_streams())
    episode = _checked(original)
    times = episode.record["start_time_ns"] + (np.arange(episode.num_frames) * NS) // 25
    cut = int(times[len(times) // 2])  # a frame's time: what it holds must have come at or before it
    changed = _perturbed_after(recording, cut)
    perturbed = _checked(
        write_bag(bag_path(tmp_path / "b", "run", "sqlite3"), "sqlite3", changed.bag_streams())
    )
    before, after_next = times <= cut, np.append(times[1:], np.iinfo(np.int64).max) <= cut
    for key, values in episode.vectors.items():
        known = after_next if key == ACTION or key.startswith("command.") else before
        np.testing.assert_array_equal(perturbed.vectors[key][known], values[known], err_msg=key)
    moved = perturbed.vectors[STATE][~before] != episode.vectors[STATE][~before]
    assert moved.any(), "the perturbation reaches no frame: the test would prove nothing"
    for camera, positions in episode.camera_positions.items():
        np.testing.assert_array_equal(perturbed.camera_positions[camera], positions)


def test_a_bag_at_the_trials_rate_converts_to_the_trials_vectors(bag_release, tmp_path):
    """Kinematics at 25 Hz, stamped just before each sample's camera frames, commands just after: each
    grid frame is one sample, and its vectors are the release's (docs/dataset.md) for that sample."""
    recording = trial_recording(bag_release, 2, kinematics_hz=25, jitter_s=0.001, camera_phase_s=0.0)
    episode = _checked(write_bag(tmp_path / "run.bag", "ros1", recording.bag_streams()))
    samples = episode.camera_positions["p1_left"]  # camera frame k is the trial's sample k
    assert np.array_equal(samples, np.arange(samples[0], samples[0] + len(samples)))
    assert len(samples) >= recording.samples - 2
    log = read_robot_log(bag_release / "2" / "Data.mat", 2)
    release = episode_vectors(log, read_calibration(bag_release), TARGET_EXTRA_ROWS)
    compared = [
        STATE,
        ACTION,
        SETPOINT,
        ARM1_POSE,
        ARM1_SETPOINT,
        "command.arm1.pose",
        "observation.arm1.joints",
        "observation.arm2.joints",
        "observation.arm1.pose_matrix",
        "observation.arm2.pose_matrix",
        "command.arm1.pose_matrix",
        "command.arm2.pose_matrix",
    ]
    for key in compared:
        ours, theirs = episode.vectors[key].astype(np.float64), release[key][samples].astype(np.float64)
        if ours.shape[1] == 7:  # quaternion signs are continuous within an episode: compare up to sign
            dots = np.abs(np.sum(ours[:, 3:] * theirs[:, 3:], axis=1))
            np.testing.assert_allclose(dots, 1, atol=1e-6, err_msg=key)
            ours, theirs = ours[:, :3], theirs[:, :3]
        np.testing.assert_allclose(ours, theirs, atol=2e-6, err_msg=key)
