"""Bags of synthetic trials in all three formats -> datasets: every row is what was last known at its
frame's time, every frame the camera message on screen then, and the features are the release's."""

from __future__ import annotations

import json

import av
import numpy as np
import pytest
from helpers.bags import COMPRESSED, FORMATS, NS, REPO, TRIALS, last_known, read_mark
from helpers.conversion_checks import episodes, frames, psnr
from scipy.spatial.transform import Rotation

from lerobot_dvrk.core.lerobot_compat import formats
from lerobot_dvrk.core.schema import (
    ACTION,
    ARM1_POSE,
    ARM1_SETPOINT,
    CAMERAS,
    NOT_A_TRIAL,
    RELEASE_ONLY,
    SETPOINT,
    SETPOINT_VALID,
    SOURCE_TRIAL,
    STATE,
    dataset_features,
    image_key,
)
from lerobot_dvrk_conversion.validate import validate_dataset

POSES = {
    # feature -> (stream, read at t (0) or at t+1 (1)): the contract, stated independently of the converter
    STATE: ("arm2.measured_cp", 0),
    SETPOINT: ("arm2.setpoint_cp", 0),
    ACTION: ("arm2.servo_cp", 1),
    ARM1_POSE: ("arm1.measured_cp", 0),
    ARM1_SETPOINT: ("arm1.setpoint_cp", 0),
    "command.arm1.pose": ("arm1.servo_cp", 1),
}
MATRICES = {
    "observation.arm2.pose_matrix": ("arm2.measured_cp", 0),
    "observation.arm1.pose_matrix": ("arm1.measured_cp", 0),
    "command.arm2.pose_matrix": ("arm2.servo_cp", 1),
    "command.arm1.pose_matrix": ("arm1.servo_cp", 1),
}
JOINTS = {"observation.arm2.joints": "arm2.measured_js", "observation.arm1.joints": "arm1.measured_js"}
CONSTANT = {SETPOINT_VALID: 1, SOURCE_TRIAL: NOT_A_TRIAL, **{key: 0 for key in RELEASE_ONLY}}


def _record(root) -> dict:
    return json.loads((root / "meta" / "bags.json").read_text())


def _grid(episode: dict, fps: int) -> np.ndarray:
    """The frame times the dataset promises: a fixed grid from the episode's first frame."""
    return episode["start_time_ns"] + (np.arange(episode["frames"], dtype=np.int64) * NS) // fps


def _held(stream, times: np.ndarray) -> np.ndarray:
    index = np.array([last_known(stream.stamps_ns, int(t)) for t in times])
    assert (index >= 0).all(), f"{stream.topic}: a frame before its first sample"
    return index


def _episode_rows(root, e: int) -> dict[str, np.ndarray]:
    eps = episodes(root)
    rows = frames(root).iloc[int(eps["dataset_from_index"].iloc[e]) : int(eps["dataset_to_index"].iloc[e])]
    return {key: np.stack(rows[key].to_numpy()).reshape(len(rows), -1) for key in rows.columns}


def test_every_observation_feature_says_where_it_comes_from():
    stated = {*POSES, *MATRICES, *JOINTS, *CONSTANT}
    observations = [
        k for k, ft in dataset_features().items() if ft["dtype"] != "video" and k.startswith("observation.")
    ]
    assert sorted(set(observations) - stated) == []


@pytest.mark.parametrize("fmt", FORMATS)
def test_features_are_exactly_the_releases(converted, fmt):
    info = json.loads((converted[fmt] / formats.INFO_PATH).read_text())
    own = {k: v for k, v in info["features"].items() if k not in formats.DEFAULT_FEATURES}
    expected = dataset_features()
    assert list(own) == list(expected)
    for key, ft in expected.items():
        assert (own[key]["dtype"], tuple(own[key]["shape"]), own[key]["names"]) == (
            ft["dtype"],
            tuple(ft["shape"]),
            ft["names"],
        ), key


@pytest.mark.parametrize("fmt", FORMATS)
def test_every_row_is_what_was_last_known_at_its_frame_time(converted, recordings, fmt):
    root = converted[fmt]
    record = _record(root)
    fps = json.loads((root / formats.INFO_PATH).read_text())["fps"]
    assert [e["bag"] for e in record["episodes"]] == [
        f"trial-{t}" + (".bag" if fmt == "ros1" else "") for t in TRIALS
    ]
    for e, trial in enumerate(TRIALS):
        streams = recordings[trial, COMPRESSED[fmt]].streams
        times = _grid(record["episodes"][e], fps)
        rows = _episode_rows(root, e)
        assert len(rows[STATE]) == len(times) >= 25
        state_q = rows[STATE][:, 3:]
        for key, (stream, ahead) in POSES.items():
            expected = streams[stream].values[_held(streams[stream], times + ahead * (NS // fps))]
            stored = rows[key].astype(np.float64)
            np.testing.assert_allclose(stored[:, :3], expected[:, :3], atol=1e-6, err_msg=key)
            np.testing.assert_allclose(np.abs(np.sum(stored[:, 3:] * expected[:, 3:], axis=1)), 1, atol=1e-6)
            same_side = state_q if key in (STATE, SETPOINT, ACTION) else rows[ARM1_POSE][:, 3:]
            assert (np.sum(stored[:, 3:] * same_side, axis=1) >= 0).all(), (
                f"{key}: sign not the measured pose's"
            )
        for q in (state_q, rows[ARM1_POSE][:, 3:]):
            assert q[0, 3] >= 0 and (np.sum(q[1:] * q[:-1], axis=1) >= 0).all()
        for key, (stream, ahead) in MATRICES.items():
            pose = streams[stream].values[_held(streams[stream], times + ahead * (NS // fps))]
            rotation = Rotation.from_quat(pose[:, 3:]).as_matrix().reshape(-1, 9)
            np.testing.assert_allclose(rows[key], np.concatenate([rotation, pose[:, :3]], axis=1), atol=1e-6)
        for key, stream in JOINTS.items():
            expected = streams[stream].values[_held(streams[stream], times)]
            np.testing.assert_allclose(rows[key], expected[:, :6], rtol=1e-6, atol=1e-9)
        for key, value in CONSTANT.items():
            assert (rows[key] == value).all(), key
        np.testing.assert_allclose(rows["timestamp"][:, 0], np.arange(len(times)) / fps, atol=1e-5)


@pytest.mark.parametrize("fmt", FORMATS)
def test_every_frame_is_the_camera_message_on_screen_at_its_time(converted, recordings, fmt):
    """Each frame carries its message's index (helpers.bags.mark): it must be the last one stamped at or
    before the frame's time; the reference camera shows each of its frames once."""
    root = converted[fmt]
    record = _record(root)
    eps = episodes(root)
    for camera in CAMERAS:
        key = image_key(camera)
        path = root / formats.VIDEO_PATH.format(video_key=key, chunk_index=0, file_index=0)
        with av.open(str(path)) as container:
            decoded = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
        start = 0
        for e, trial in enumerate(TRIALS):
            stream = recordings[trial, COMPRESSED[fmt]].streams[f"camera.{camera}"]
            expected = _held(stream, _grid(record["episodes"][e], 25))
            assert int(eps[f"videos/{key}/from_timestamp"].iloc[e] * 25 + 0.5) == start
            shown = decoded[start : start + len(expected)]
            assert [read_mark(image) for image in shown] == expected.tolist(), f"{camera} episode {e}"
            worst = min(psnr(image, stream.values[i]) for image, i in zip(shown, expected, strict=True))
            assert worst > (28 if COMPRESSED[fmt] else 30), f"{camera} episode {e}: {worst:.1f} dB"
            if camera == record["episodes"][e]["reference_camera"]:
                assert np.array_equal(np.diff(expected), np.ones(len(expected) - 1)), "reference frame reused"
            start += len(expected)
        assert start == len(decoded)


@pytest.mark.parametrize("fmt", FORMATS)
def test_dataset_validates_and_loads_with_lerobot(converted, fmt):
    result = validate_dataset(converted[fmt], REPO, decode_all=True, load=True)
    assert result.problems == []


def test_the_record_says_which_clock_each_topic_used(converted):
    record = _record(converted["mcap"])
    topics = record["episodes"][0]["topics"]
    assert {t["stamps"] for t in topics.values()} == {"header"}
    assert topics["camera.p1_left"]["type"] == "sensor_msgs/msg/CompressedImage"
    assert record["streams"] == {
        "cameras": list(CAMERAS),
        "arm1": True,
        "servo_cp": {"arm2": True, "arm1": True},
        "measured_js": {"arm2": True, "arm1": True},
    }
    card = (converted["mcap"] / "README.md").read_text()
    assert "`/PSM2/servo_cp`" in card and "trial-1" in card
