"""What the converter writes without LeRobot (lerobot_compat.formats) is what the installed LeRobot
itself writes and expects."""

from __future__ import annotations

import numpy as np
import pytest

from lerobot_dvrk.core.lerobot_compat import datasets, formats
from lerobot_dvrk_conversion.video_io import VideoWriter


@pytest.mark.parametrize("vcodec", formats.VCODECS)
@pytest.mark.parametrize("threads", [1, 2])
def test_encoder_options_are_lerobots(vcodec, threads):
    assert formats.encoder_options(vcodec, threads) == datasets.lerobot_encoder_options(vcodec, threads)


def test_an_unknown_codec_is_refused_by_name():
    with pytest.raises(ValueError, match="'libx265'"):
        formats.encoder_options("libx265")


@pytest.mark.parametrize("vcodec", formats.VCODECS)
def test_video_feature_info_is_what_lerobot_records(vcodec, tmp_path):
    """Same keys in the same order and the same values (LeRobot 0.4.4 requires equal features to merge)."""
    path = tmp_path / "video.mp4"
    with VideoWriter(path, 64, 48, 25, vcodec) as writer:
        for _ in range(4):
            writer.write(np.zeros((48, 64, 3), dtype=np.uint8))
    codec = "av1" if vcodec == "libsvtav1" else "h264"
    ours = formats.video_feature_info(codec, vcodec, 48, 64, 25)
    theirs = datasets.lerobot_video_info(path, vcodec)
    assert list(ours.items()) == list(theirs.items())


def test_layout_constants_are_lerobots():
    from lerobot_dvrk.core.lerobot_compat.datasets import CODEBASE_VERSION, HF_LEROBOT_HOME, INFO_PATH

    assert formats.CODEBASE_VERSION == CODEBASE_VERSION
    assert formats.INFO_PATH == INFO_PATH
    assert formats.lerobot_home() == HF_LEROBOT_HOME


def test_a_new_lerobot_dataset_has_the_layout_formats_names(tmp_path):
    meta = datasets.LeRobotDatasetMetadata.create(
        repo_id="local/layout",
        fps=25,
        features={"x": {"dtype": "float32", "shape": (2,), "names": ["a", "b"]}},
        root=tmp_path / "ds",
        use_videos=True,
    )
    info = meta.info if isinstance(meta.info, dict) else meta.info.to_dict()
    assert info["codebase_version"] == formats.CODEBASE_VERSION
    assert info["chunks_size"] == formats.CHUNKS_SIZE
    assert info["data_files_size_in_mb"] == formats.DATA_FILES_SIZE_IN_MB
    assert info["video_files_size_in_mb"] == formats.VIDEO_FILES_SIZE_IN_MB
    assert info["data_path"] == formats.DATA_PATH
    assert info["video_path"] == formats.VIDEO_PATH
    defaults = {k: v for k, v in info["features"].items() if k != "x"}
    assert {k: {**v, "shape": tuple(v["shape"])} for k, v in defaults.items()} == formats.DEFAULT_FEATURES
    assert list(info["features"]) == ["x", *formats.DEFAULT_FEATURES]
