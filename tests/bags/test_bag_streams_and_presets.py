"""What a dataset holds when the bags record less than the release, the dVRK 1.x preset and its types,
and a bag whose images fail only when decoded (found while encoding; `resume` reuses the rest)."""

from __future__ import annotations

import json
import shutil

import av
import numpy as np
import pyarrow.parquet as pq
import pytest
from helpers.bags import (
    COMPRESSED_IMAGE,
    NS,
    TRANSFORM_STAMPED,
    bag_path,
    last_known,
    read_mark,
    trial_recording,
    with_stream,
    write_bag,
)

from lerobot_dvrk.core.lerobot_compat import formats
from lerobot_dvrk.core.schema import ACTION, IMAGE_KEYS, dataset_features, image_key
from lerobot_dvrk_conversion.bags.convert import check_bags, convert_bags
from lerobot_dvrk_conversion.bags.errors import BadBagsError
from lerobot_dvrk_conversion.bags.features import ARM1_FEATURES
from lerobot_dvrk_conversion.bags.settings import BagSettings
from lerobot_dvrk_conversion.bags.topic_map import build_topic_map
from lerobot_dvrk_conversion.validate import validate_dataset


def test_fewer_cameras_no_arm1_no_servo_no_joints_and_resized_frames(bag_release, tmp_path):
    recording = trial_recording(
        bag_release, 1, cameras=("p2_left", "p2_right"), arm1=False, servo=False, joints=False
    )
    right = recording.streams["camera.p2_right"]
    bigger = [np.repeat(np.repeat(image, 2, axis=0), 2, axis=1) for image in right.values]  # 620x488
    recording = with_stream(recording, "camera.p2_right", values=bigger)
    folder = tmp_path / "bags"
    write_bag(bag_path(folder, "run", "mcap"), "mcap", recording.bag_streams())
    root = tmp_path / "dataset"
    with pytest.raises(BadBagsError, match="frames are 620x488, the dataset's are 310x244: pass --resize"):
        convert_bags(folder, "local/few", root, vcodec="h264", workers=2)
    report = convert_bags(folder, "local/few", root, BagSettings(resize=True), vcodec="h264", workers=2)
    features = json.loads((root / formats.INFO_PATH).read_text())["features"]
    dropped = {*ARM1_FEATURES, *(k for k in IMAGE_KEYS if not k.startswith("observation.images.p2_"))}
    assert set(dataset_features()) - set(features) == dropped
    assert report.streams.cameras == ("p2_left", "p2_right")
    card = (root / "README.md").read_text()
    assert "The bags record 2 of the release's six cameras" in card and "The bags record no arm 1" in card
    assert "`observation.arm2.joints` is zero" in card and "is its setpoint_cp at the next frame" in card
    assert validate_dataset(root, "local/few", decode_all=True, load=False).problems == []

    record = json.loads((root / "meta" / "bags.json").read_text())["episodes"][0]
    times = record["start_time_ns"] + (np.arange(record["frames"]) * NS) // 25
    table = pq.read_table(root / formats.DATA_PATH.format(chunk_index=0, file_index=0))
    action = np.stack(table.column(ACTION).to_numpy(zero_copy_only=False))
    setpoint = recording.streams["arm2.setpoint_cp"]
    expected = setpoint.values[[last_known(setpoint.stamps_ns, int(t) + NS // 25) for t in times]]
    np.testing.assert_allclose(action[:, :3], expected[:, :3], atol=1e-6)
    assert not np.stack(table.column("observation.arm2.joints").to_numpy(zero_copy_only=False)).any()
    for camera, check_marks in (("p2_left", True), ("p2_right", False)):
        path = root / formats.VIDEO_PATH.format(video_key=image_key(camera), chunk_index=0, file_index=0)
        with av.open(str(path)) as container:
            decoded = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
        assert len(decoded) == record["frames"] and decoded[0].shape == (244, 310, 3)
        if check_marks:
            stream = recording.streams[f"camera.{camera}"]
            shown = [last_known(stream.stamps_ns, int(t)) for t in times]
            assert [read_mark(image) for image in decoded] == shown


def test_the_dvrk1_preset_transforms_and_a_command_without_header(bag_release, tmp_path):
    """dVRK 1.x names; arm 1 as TransformStamped (dVRK 2.0-2.1); arm 2's command a bare Pose, which has
    no stamp of its own, so the bag's receive time stamps it (and the record says so)."""
    topics = build_topic_map("dvrk1", {"arm1": "/dvrk/PSM1", "arm2": "/dvrk/PSM2"})
    crtk_to_dvrk1 = {
        stream: topics.topics[stream] for stream in topics.topics if not stream.startswith("camera.")
    }
    recording = trial_recording(
        bag_release,
        2,
        cameras=("p1_left",),
        topics={**crtk_to_dvrk1, "camera.p1_left": topics.topics["camera.p1_left"]},
    )
    recording = with_stream(recording, "arm1.measured_cp", msgtype=TRANSFORM_STAMPED)
    recording = with_stream(recording, "arm2.servo_cp", msgtype="geometry_msgs/msg/Pose")
    bag = write_bag(tmp_path / "peg.bag", "ros1", recording.bag_streams())
    checked = check_bags(bag, BagSettings(topics=topics), workers=1)
    assert checked.bad == []
    episode = checked.inspected[0]
    clocks = {stream: t["stamps"] for stream, t in episode.record["topics"].items()}
    assert clocks.pop("arm2.servo_cp") == "receive" and set(clocks.values()) == {"header"}
    assert episode.record["topics"]["arm1.measured_cp"]["type"] == TRANSFORM_STAMPED
    assert episode.record["topics"]["arm2.measured_cp"]["topic"] == "/dvrk/PSM2/position_cartesian_current"
    servo = recording.streams["arm2.servo_cp"]
    times = episode.record["start_time_ns"] + (np.arange(episode.num_frames) * NS) // 25
    expected = servo.values[[last_known(servo.receive_ns, int(t) + NS // 25) for t in times]]
    np.testing.assert_allclose(episode.vectors[ACTION][:, :3], expected[:, :3], atol=1e-6)


def test_images_that_fail_to_decode_are_found_while_encoding_and_resume_reuses_the_rest(
    bag_release, tmp_path
):
    folder = tmp_path / "bags"
    good = trial_recording(bag_release, 1, cameras=("p1_left",), compressed=True)
    write_bag(bag_path(folder, "a-good", "mcap"), "mcap", good.bag_streams())
    broken = trial_recording(bag_release, 2, cameras=("p1_left",), compressed=True)
    stream = broken.streams["camera.p1_left"]
    assert stream.msgtype == COMPRESSED_IMAGE
    bad = write_bag(bag_path(folder, "b-bad", "mcap"), "mcap", broken.bag_streams())
    (storage,) = bad.glob("*.mcap")
    data = bytearray(storage.read_bytes())
    frame_header = data.find(b"\xff\xc0\x00\x11\x08\x00\xf4\x01\x36\x03", len(data) // 2)
    data[frame_header + 9] = (
        0  # an image mid-bag with no colour components: its size reads, it does not decode
    )
    storage.write_bytes(bytes(data))
    root = tmp_path / "dataset"
    with pytest.raises(BadBagsError) as caught:
        convert_bags(folder, "local/resume", root, vcodec="h264", workers=2)
    message = str(caught.value)
    assert "found while encoding" in message and "--resume" in message and not root.exists()
    assert "  b-bad: /p1/left/image_raw: message " in message and "a-good" not in message
    assert (root.with_name(f".{root.name}.work")).is_dir()
    write_bag(bag_path(tmp_path / "fixed", "b-bad", "mcap"), "mcap", broken.bag_streams())
    shutil.rmtree(bad)
    (tmp_path / "fixed" / "b-bad").rename(bad)
    report = convert_bags(folder, "local/resume", root, vcodec="h264", workers=2, resume=True)
    assert report.reused == ["a-good"] and report.bags == ["a-good", "b-bad"]
