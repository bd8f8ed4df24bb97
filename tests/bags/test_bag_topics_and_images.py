"""The topic map (presets, namespaces, mapping file, flags) and the image messages' decoding."""

from __future__ import annotations

import io
from types import SimpleNamespace

import numpy as np
import pytest
from helpers.bags import jpeg
from PIL import Image

from lerobot_dvrk_conversion.bags.images import ImageDecoder, ImageProblem, image_size
from lerobot_dvrk_conversion.bags.message_kinds import Kind
from lerobot_dvrk_conversion.bags.topic_map import TopicMapError, build_topic_map


def test_the_default_map_is_crtk_under_each_arms_namespace():
    topics = build_topic_map()
    assert topics.topics["arm2.measured_cp"] == "/PSM2/measured_cp"
    assert topics.topics["arm1.servo_cp"] == "/PSM1/servo_cp"
    assert topics.topics["camera.p2_right"] == "/p2/right/image_raw"
    assert topics.explicit == frozenset()
    assert topics.required("arm2.setpoint_cp") and not topics.required("arm1.measured_cp")


def test_the_dvrk1_preset_and_namespaces():
    topics = build_topic_map("dvrk1", {"arm2": "dvrk/PSM3/"})
    assert topics.topics["arm2.measured_cp"] == "/dvrk/PSM3/position_cartesian_current"
    assert topics.topics["arm2.setpoint_cp"] == "/dvrk/PSM3/position_cartesian_desired"
    assert topics.topics["arm1.measured_js"] == "/PSM1/state_joint_current"
    assert topics.topics["camera.p1_left"] == "/jhu_daVinci/left/decklink/camera/image_raw"


def test_a_mapping_file_then_flags_override_the_preset(tmp_path):
    mapping = tmp_path / "lab.toml"
    mapping.write_text(
        'preset = "dvrk1"\n[namespaces]\narm1 = "/PSM3"\n[topics]\n"arm2.servo_cp" = "/teleop/servo"\n'
        '[cameras]\np1_left = "/ecm/left/image_raw"\np3_right = ""\n'
    )
    topics = build_topic_map(None, None, mapping, {"camera.p1_left": "/ecm/left/compressed"})
    assert topics.preset == "dvrk1"
    assert topics.topics["arm1.measured_cp"] == "/PSM3/position_cartesian_current"
    assert topics.topics["arm2.servo_cp"] == "/teleop/servo"
    assert topics.topics["camera.p1_left"] == "/ecm/left/compressed"
    assert "camera.p3_right" not in topics.topics
    assert topics.explicit == frozenset({"arm2.servo_cp", "camera.p1_left"})
    assert build_topic_map("dvrk2", None, mapping).topics["arm2.measured_cp"] == "/PSM2/measured_cp"


@pytest.mark.parametrize(
    "text, words",
    [
        ('[topics]\n"arm3.measured_cp" = "/x"\n', "unknown stream 'arm3.measured_cp'"),
        ('[cameras]\np4_left = "/x"\n', "[cameras] ['p4_left']"),
        ('preset = "dvrk3"\n', "unknown preset 'dvrk3'"),
        ("[topics\n", "not a readable TOML"),
        ('[namespaces]\necm = "/ECM"\n', "only arm1, arm2 have a namespace"),
    ],
)
def test_a_bad_mapping_file_is_refused_naming_its_problem(tmp_path, text, words):
    mapping = tmp_path / "bad.toml"
    mapping.write_text(text)
    with pytest.raises(TopicMapError) as caught:
        build_topic_map(None, None, mapping)
    assert words in str(caught.value)


def _raw(image: np.ndarray, encoding: str, pad: int = 0) -> SimpleNamespace:
    height, width = image.shape[:2]
    rows = image.reshape(height, -1)
    padded = np.concatenate([rows, np.zeros((height, pad), np.uint8)], axis=1)
    return SimpleNamespace(
        height=height,
        width=width,
        encoding=encoding,
        is_bigendian=0,
        step=padded.shape[1],
        data=padded.reshape(-1),
    )


def _rgb() -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.integers(0, 256, (244, 310, 3), dtype=np.uint8)


@pytest.mark.parametrize("pad", [0, 10])
def test_raw_images_decode_to_their_pixels_whatever_the_row_padding(pad):
    rgb = _rgb()
    decoder = ImageDecoder()
    for encoding, data in (
        ("rgb8", rgb),
        ("bgr8", rgb[..., ::-1]),
        ("rgba8", np.dstack([rgb, rgb[..., :1]])),
    ):
        frame = decoder.decode(_raw(np.ascontiguousarray(data), encoding, pad), Kind.IMAGE)
        assert np.array_equal(frame.to_ndarray(format="rgb24"), rgb), encoding
    gray = decoder.decode(_raw(rgb[..., 0].copy(), "mono8", pad), Kind.IMAGE)
    assert np.array_equal(gray.to_ndarray(format="gray"), rgb[..., 0])


def test_a_raw_image_that_is_not_well_formed_is_refused():
    message = _raw(_rgb(), "rgb8")
    with pytest.raises(ImageProblem, match="encoding '32FC1' is not supported"):
        image_size(SimpleNamespace(**{**vars(message), "encoding": "32FC1"}), Kind.IMAGE)
    with pytest.raises(ImageProblem, match="bytes of data for 244 rows"):
        image_size(SimpleNamespace(**{**vars(message), "data": message.data[:1000]}), Kind.IMAGE)


def test_compressed_images_give_their_size_without_decoding_and_decode_close_to_the_source():
    rgb = np.full((240, 320, 3), 90, np.uint8)
    rgb[40:80, 100:200] = (220, 30, 30)
    png = io.BytesIO()
    Image.fromarray(rgb).save(png, format="PNG")
    decoder = ImageDecoder()
    for data, exact in ((jpeg(rgb), False), (png.getvalue(), True)):
        message = SimpleNamespace(format="whatever", data=np.frombuffer(data, np.uint8))
        assert image_size(message, Kind.COMPRESSED) == (320, 240)
        decoded = decoder.decode(message, Kind.COMPRESSED).to_ndarray(format="rgb24")
        if exact:
            assert np.array_equal(decoded, rgb)
        else:
            assert np.abs(decoded.astype(int) - rgb).mean() < 3
    with pytest.raises(ImageProblem, match="neither JPEG nor PNG"):
        image_size(SimpleNamespace(format="jpeg", data=np.zeros(100, np.uint8)), Kind.COMPRESSED)
    with pytest.raises(ImageProblem, match="without a frame header"):
        image_size(
            SimpleNamespace(format="jpeg", data=np.frombuffer(jpeg(rgb)[:40], np.uint8)), Kind.COMPRESSED
        )
