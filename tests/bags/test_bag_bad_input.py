"""Bad bags: one error per bag naming the bag, the topic and the problem, all before anything is
encoded; nothing left at the output; `--skip-bad` converts the rest."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from helpers.bags import (
    JOINT_STATE,
    bag_path,
    strip_definitions,
    trial_recording,
    truncate,
    with_stream,
    write_bag,
)

from lerobot_dvrk_conversion.bags.bag_reader import TypeSettings
from lerobot_dvrk_conversion.bags.convert import check_bags, convert_bags
from lerobot_dvrk_conversion.bags.errors import BadBagsError
from lerobot_dvrk_conversion.bags.settings import BagSettings

CAMERAS = ("p1_left", "p1_right")
TOOL_POSE = "lab_msgs/msg/ToolPose"
TOOL_POSE_MSG = "std_msgs/Header header\ngeometry_msgs/Pose pose\n"


def _images(recording, camera: str, size: tuple[int, int], at: slice) -> list[np.ndarray]:
    images = list(recording.streams[f"camera.{camera}"].values)
    for k in range(len(images))[at]:
        images[k] = np.zeros((size[1], size[0], 3), np.uint8)
    return images


def _backwards(stream):
    stamps = stream.stamps_ns.copy()
    stamps[20], stamps[21] = stamps[21], stamps[20]
    return stamps


# bag name -> (how to make it from a good recording, topic named, words of the problem)
DAMAGES = {
    "truncated.mcap": ("truncated mcap", None, "cannot be read"),
    "truncated-ros1.bag": ("truncated ros1", None, "cannot be read"),
    "garbage.db3": ("garbage", None, "cannot be read"),
    "no-servo": ("drop arm2.servo_cp", "/PSM2/servo_cp", "mapped topic missing (arm2.servo_cp, recorded by"),
    "backwards": (
        "backwards arm1.measured_cp",
        "/PSM1/measured_cp",
        "header stamps go backwards: message 21 is",
    ),
    "big-frames.bag": (
        "frames 320x240",
        "/p1/right/image_raw",
        "frames are 320x240, the dataset's are 310x244",
    ),
    "size-change": (
        "one frame 300x244",
        "/p1/left/image_raw",
        "message 5 is 300x244 where the camera's first",
    ),
    "old-custom": ("custom type, no definitions", "/PSM2/measured_cp", f"type {TOOL_POSE} has no definition"),
    "gap": ("gap in arm2.measured_cp", "/PSM2/measured_cp", "gap in the recording"),
    "wrong-type": (
        "joints on arm2.setpoint_cp",
        "/PSM2/setpoint_cp",
        "sensor_msgs/msg/JointState is not pose",
    ),
    "bad-quaternion": ("quaternion of norm 0.5", "/PSM1/servo_cp", "message 7: quaternion of norm 0.5"),
}


def _make(kind: str, name: str, folder: Path, recording) -> None:
    if kind.startswith("truncated"):
        fmt = "ros1" if "ros1" in kind else "mcap"
        (folder / ".tmp").mkdir(exist_ok=True)
        written = write_bag(folder / ".tmp" / f"bag-{fmt}", fmt, recording.bag_streams())
        source = written if fmt == "ros1" else next(written.glob("*.mcap"))
        shutil.move(source, folder / name)
        truncate(folder / name)
        shutil.rmtree(folder / ".tmp")
        return
    if kind == "garbage":
        (folder / name).write_bytes(np.random.default_rng(0).bytes(5000))
        return
    fmt, custom = "sqlite3", None
    if kind == "drop arm2.servo_cp":
        recording = with_stream(recording, "arm2.servo_cp", drop=True)
    elif kind == "backwards arm1.measured_cp":
        fmt = "mcap"
        recording = with_stream(
            recording, "arm1.measured_cp", stamps_ns=_backwards(recording.streams["arm1.measured_cp"])
        )
    elif kind == "frames 320x240":
        fmt = "ros1"
        recording = with_stream(
            recording, "camera.p1_right", values=_images(recording, "p1_right", (320, 240), slice(None))
        )
    elif kind == "one frame 300x244":
        recording = with_stream(
            recording, "camera.p1_left", values=_images(recording, "p1_left", (300, 244), slice(5, 6))
        )
    elif kind == "custom type, no definitions":
        recording = with_stream(recording, "arm2.measured_cp", msgtype=TOOL_POSE)
        custom = {TOOL_POSE: TOOL_POSE_MSG}
    elif kind == "gap in arm2.measured_cp":
        stream = recording.streams["arm2.measured_cp"]
        keep = np.r_[0:40, 70 : len(stream)]  # 0.3 s of 100 Hz samples lost
        recording = with_stream(
            recording,
            "arm2.measured_cp",
            stamps_ns=stream.stamps_ns[keep],
            receive_ns=stream.receive_ns[keep],
            values=stream.values[keep],
        )
    elif kind == "joints on arm2.setpoint_cp":
        stream = recording.streams["arm2.setpoint_cp"]
        recording = with_stream(
            recording, "arm2.setpoint_cp", msgtype=JOINT_STATE, values=stream.values[:, :6]
        )
    elif kind == "quaternion of norm 0.5":
        values = recording.streams["arm1.servo_cp"].values.copy()
        values[7, 3:] = [0.0, 0.0, 0.0, 0.5]
        recording = with_stream(recording, "arm1.servo_cp", values=values)
    path = write_bag(folder / name, fmt, recording.bag_streams(), custom)
    if kind == "custom type, no definitions":
        strip_definitions(path)


@pytest.fixture(scope="module")
def bad_folder(bag_release, tmp_path_factory) -> Path:
    """Two good bags and one of each damage (two cameras each, to keep the bags small)."""
    folder = tmp_path_factory.mktemp("bad_bags")
    recordings = [trial_recording(bag_release, t, cameras=CAMERAS) for t in (1, 2)]
    write_bag(folder / "good.bag", "ros1", recordings[0].bag_streams())
    write_bag(bag_path(folder, "good-2", "sqlite3"), "sqlite3", recordings[1].bag_streams())
    for name, (kind, _, _) in DAMAGES.items():
        _make(kind, name, folder, recordings[1])
    return folder


@pytest.fixture(scope="module")
def checked(bad_folder):
    return check_bags(bad_folder, BagSettings(), workers=2)


def test_one_error_per_bad_bag_naming_bag_topic_and_problem(checked):
    errors = {Path(e.bag).name: e for e in checked.bad}
    assert sorted(errors) == sorted(DAMAGES)
    for name, (_, topic, words) in DAMAGES.items():
        assert errors[name].topic == topic, name
        assert words in errors[name].problem, f"{name}: {errors[name].problem}"
    assert [bag.name for bag in checked.inspected] == ["good-2", "good.bag"]


def test_nothing_is_written_and_every_bad_bag_is_listed(bad_folder, tmp_path):
    root = tmp_path / "out" / "dataset"
    with pytest.raises(BadBagsError) as caught:
        convert_bags(bad_folder, "local/bad", root, vcodec="h264", workers=2)
    message = str(caught.value)
    assert message.startswith(f"{len(DAMAGES)} bad bag(s) in {bad_folder} (nothing was encoded")
    for name, (_, topic, words) in DAMAGES.items():
        assert f"  {name}: {topic + ': ' if topic else ''}" in message and words in message
    assert not (tmp_path / "out").exists() or list((tmp_path / "out").iterdir()) == []


def test_skip_bad_converts_the_rest_and_records_what_it_skipped(bad_folder, tmp_path):
    root = tmp_path / "dataset"
    report = convert_bags(bad_folder, "local/bad", root, vcodec="h264", workers=2, skip_bad=True)
    assert report.bags == ["good-2", "good.bag"]
    assert sorted(report.skipped) == sorted(DAMAGES)
    record = json.loads((root / "meta" / "bags.json").read_text())
    assert sorted(record["skipped_bags"]) == sorted(DAMAGES)
    assert (
        str(bad_folder) not in json.dumps(record) and str(bad_folder) not in (root / "README.md").read_text()
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dataset"]  # the work folder is gone


def test_a_custom_type_converts_once_its_definition_is_given(bad_folder, tmp_path):
    package = tmp_path / "msgs" / "lab_msgs" / "msg"
    package.mkdir(parents=True)
    (package / "ToolPose.msg").write_text(TOOL_POSE_MSG)
    settings = BagSettings(types=TypeSettings(msg_dirs=(tmp_path / "msgs",)))
    checked = check_bags(bad_folder / "old-custom", settings, workers=1)
    assert (
        checked.bad == [] and checked.inspected[0].record["topics"]["arm2.measured_cp"]["type"] == TOOL_POSE
    )


def test_an_old_db3_of_standard_types_reads_with_the_default_type_store(recordings, tmp_path):
    bag = write_bag(bag_path(tmp_path, "old", "sqlite3"), "sqlite3", recordings[1, False].bag_streams())
    strip_definitions(bag)
    checked = check_bags(bag, BagSettings(), workers=1)
    assert checked.bad == [] and checked.inspected[0].num_frames > 20
    unknown = BagSettings(types=TypeSettings(store="ros2_nonesuch"))
    with pytest.raises(ValueError, match="unknown type store 'ros2_nonesuch'"):
        check_bags(bag, unknown, workers=1)


def test_zero_stamps_are_invalid_data_and_left_out(recordings, tmp_path):
    recording = recordings[1, False]
    stamps = recording.streams["arm2.measured_cp"].stamps_ns.copy()
    stamps[[30, 31]] = 0  # CRTK: a zero stamp marks invalid data
    changed = with_stream(recording, "arm2.measured_cp", stamps_ns=stamps)
    checked = check_bags(write_bag(tmp_path / "run.bag", "ros1", changed.bag_streams()), BagSettings(), 1)
    topic = checked.inspected[0].record["topics"]["arm2.measured_cp"]
    assert topic["stamps"] == "header" and topic["dropped_zero_stamp"] == 2


def test_an_explicitly_mapped_topic_is_required(recordings, tmp_path):
    from lerobot_dvrk_conversion.bags.topic_map import build_topic_map

    bag = write_bag(tmp_path / "run.bag", "ros1", recordings[1, False].bag_streams())
    topics = build_topic_map(overrides={"camera.p1_left": "/ecm/left/image_raw"})
    checked = check_bags(bag, BagSettings(topics=topics), workers=1)
    (error,) = checked.bad
    assert error.topic == "/ecm/left/image_raw" and "named by the topic map" in error.problem
