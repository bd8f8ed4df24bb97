"""The dataset the converter writes without LeRobot is the one LeRobot's own recording path writes for
the same episodes, and the installed LeRobot reads it (one file or rotated over several)."""

from __future__ import annotations

import json
from dataclasses import dataclass

import av
import numpy as np
import pyarrow.parquet as pq
import pytest

from lerobot_dvrk.core.lerobot_compat import LEROBOT_VERSION, formats
from lerobot_dvrk.core.lerobot_compat.datasets import (
    LeRobotDataset,
    create_recording_dataset,
    finish_recording,
)
from lerobot_dvrk.core.schema import (
    CAMERAS,
    FPS,
    IMAGE_KEYS,
    ROBOT_TYPE,
    STATE,
    TASK,
    VIDEO_HEIGHT,
    VIDEO_WIDTH,
    dataset_features,
    image_key,
)
from lerobot_dvrk_conversion.calibration import read_calibration
from lerobot_dvrk_conversion.convert import convert_release
from lerobot_dvrk_conversion.dataset_writer import DatasetSpec, write_dataset
from lerobot_dvrk_conversion.episode import inspect_trial, synced_episode
from lerobot_dvrk_conversion.episode_source import EpisodeSource, FrameSource
from lerobot_dvrk_conversion.raw_layout import TrialFiles, read_start_offsets
from lerobot_dvrk_conversion.synth import write_synthetic_release

pytestmark = pytest.mark.every_release

REPO = "local/writer"
EXTRA_COLUMNS = {"trial", "split", "source_frame_count", "video_start_offset_s"}
"""The converter's own meta/episodes columns, beside LeRobot's."""


@pytest.fixture(scope="module")
def raw(tmp_path_factory):
    return write_synthetic_release(
        tmp_path_factory.mktemp("writer") / "Data", trials=[1, 2], seed=3, samples=24
    )


@pytest.fixture(scope="module")
def ours(raw, tmp_path_factory):
    root = tmp_path_factory.mktemp("ours") / "ds"
    convert_release(raw, REPO, root, vcodec="h264", workers=2)
    return root


@pytest.fixture(scope="module")
def lerobots(raw, ours, tmp_path_factory):
    """The same episodes through LeRobot's add_frame / save_episode."""
    root = tmp_path_factory.mktemp("lerobot") / "ds"
    info = json.loads((ours / formats.INFO_PATH).read_text())
    features = {
        k: {**v, "shape": tuple(v["shape"])}
        for k, v in info["features"].items()
        if k not in formats.DEFAULT_FEATURES
    }
    for ft in features.values():
        ft.pop("info", None)
    dataset = create_recording_dataset(REPO, FPS, features, root, ROBOT_TYPE, 4, "h264")
    calibration, offsets = read_calibration(raw), read_start_offsets(raw)
    for trial in (1, 2):
        episode = synced_episode(
            inspect_trial(TrialFiles(trial, raw / str(trial)), offsets[trial], None), calibration, 3
        )
        streams = [episode.cameras[c].frames() for c in CAMERAS]
        for k, frames in enumerate(zip(*streams, strict=True)):
            frame = {image_key(c): f.to_ndarray(format="rgb24") for c, f in zip(CAMERAS, frames, strict=True)}
            frame.update({key: value[k] for key, value in episode.vectors.items()})
            dataset.add_frame({**frame, "task": TASK})
        dataset.save_episode()
    finish_recording(dataset)
    return root


def _episodes(root) -> dict:
    return pq.read_table(next((root / "meta/episodes").rglob("*.parquet"))).to_pydict()


def test_info_json_is_lerobots(ours, lerobots):
    assert json.loads((ours / formats.INFO_PATH).read_text()) == json.loads(
        (lerobots / formats.INFO_PATH).read_text()
    )


def test_episode_metadata_has_lerobots_columns_and_values(ours, lerobots):
    mine, theirs = _episodes(ours), _episodes(lerobots)
    assert set(mine) - set(theirs) == EXTRA_COLUMNS
    assert set(theirs) <= set(mine)
    exact_stats = LEROBOT_VERSION.minor >= 7  # earlier releases accumulate float32 data in float32
    for column, values in theirs.items():
        if not column.startswith("stats/") or column.endswith("/count"):
            assert mine[column] == values, column
        elif exact_stats or column.rsplit("/", 1)[1] in ("min", "max", "mean"):
            rtol = 1e-5 if exact_stats else 1e-3  # float32 sums of an image's pixels round at 1e-4
            np.testing.assert_allclose(
                np.asarray(mine[column]), np.asarray(values), rtol=rtol, atol=1e-9, err_msg=column
            )


def test_data_rows_are_lerobots(ours, lerobots):
    mine = pq.read_table(next((ours / "data").rglob("*.parquet")))
    theirs = pq.read_table(next((lerobots / "data").rglob("*.parquet")))
    assert mine.column_names == theirs.column_names
    for name in theirs.column_names:
        assert mine.column(name).to_pylist() == theirs.column(name).to_pylist(), name
    assert pq.ParquetFile(next((ours / "data").rglob("*.parquet"))).num_row_groups == 2  # one per episode


def test_stats_json_is_lerobots(ours, lerobots):
    mine = json.loads((ours / formats.STATS_PATH).read_text())
    theirs = json.loads((lerobots / formats.STATS_PATH).read_text())
    assert set(mine) == set(theirs)
    for key, stats in theirs.items():
        for name in ("min", "max", "count") if LEROBOT_VERSION.minor < 7 else stats:
            np.testing.assert_allclose(
                np.asarray(mine[key][name]), np.asarray(stats[name]), rtol=1e-5, err_msg=key
            )


def test_lerobot_reads_the_same_items_from_both(ours, lerobots):
    mine, theirs = LeRobotDataset(REPO, root=ours), LeRobotDataset(REPO, root=lerobots)
    assert len(mine) == len(theirs) == 48
    assert mine.meta.tasks.equals(theirs.meta.tasks)
    for index in (0, 23, 24, 47):
        a, b = mine[index], theirs[index]
        assert a["task"] == b["task"] == TASK
        for key, value in b.items():
            if key in IMAGE_KEYS:  # two h264 encodes of the same pixels (ours from yuv, LeRobot's from png)
                assert float((a[key] - value).abs().mean()) < 3 / 255, key
            elif hasattr(value, "shape"):
                np.testing.assert_array_equal(a[key].numpy(), value.numpy(), err_msg=key)


def test_videos_rotate_into_new_files_and_still_load(raw, ours, tmp_path, monkeypatch):
    """With LeRobot's size limits below one episode, each episode starts its own data and video files."""
    monkeypatch.setattr(formats, "VIDEO_FILES_SIZE_IN_MB", 1e-6)
    monkeypatch.setattr(formats, "DATA_FILES_SIZE_IN_MB", 1e-6)
    root = tmp_path / "rotated"
    convert_release(raw, REPO, root, vcodec="h264", workers=1)
    episodes = _episodes(root)
    assert episodes["data/file_index"] == [0, 1]
    assert episodes[f"videos/{IMAGE_KEYS[0]}/file_index"] == [0, 1]
    assert episodes[f"videos/{IMAGE_KEYS[0]}/from_timestamp"] == [0.0, 0.0]
    rotated, single = LeRobotDataset(REPO, root=root), LeRobotDataset(REPO, root=ours)
    for index in (0, 30, 47):
        np.testing.assert_array_equal(
            rotated[index][IMAGE_KEYS[3]].numpy(), single[index][IMAGE_KEYS[3]].numpy()
        )


@dataclass(frozen=True)
class ShadedFrames(FrameSource):
    """n frames of the dataset's size, frame k a flat shade 8 * k + `base`."""

    n: int
    base: int

    @property
    def num_frames(self) -> int:
        return self.n

    def frames(self):
        for k in range(self.n):
            rgb = np.full((VIDEO_HEIGHT, VIDEO_WIDTH, 3), self.base + 8 * k, dtype=np.uint8)
            yield av.VideoFrame.from_ndarray(rgb, format="rgb24")


def test_any_episode_source_at_any_rate_and_with_fewer_features(tmp_path):
    """What a bag gives the writer: two cameras, a few vectors, 30 fps; LeRobot reads it at that rate."""
    features = {
        key: ft for key, ft in dataset_features().items() if key in (IMAGE_KEYS[0], IMAGE_KEYS[3], STATE)
    }
    episodes = [
        EpisodeSource(
            name=f"recording {i}",
            vectors={STATE: np.tile(np.array([0.1 * i, 0, 0, 0, 0, 0, 1], np.float32), (n, 1))},
            cameras={CAMERAS[0]: ShadedFrames(n, 20), CAMERAS[3]: ShadedFrames(n, 100)},
            columns={"origin": f"run-{i}"},
        )
        for i, n in enumerate((9, 14))
    ]
    spec = DatasetSpec("local/any", features, vcodec="h264", fps=30, robot_type="dvrk")
    write_dataset(episodes, spec, tmp_path / "ds", tmp_path / "work", workers=2)
    info = json.loads((tmp_path / "ds" / formats.INFO_PATH).read_text())
    assert info["fps"] == 30 and info["features"][IMAGE_KEYS[0]]["info"]["video.fps"] == 30
    assert set(info["features"]) == {*features, *formats.DEFAULT_FEATURES}
    assert _episodes(tmp_path / "ds")["origin"] == ["run-0", "run-1"]
    dataset = LeRobotDataset("local/any", root=tmp_path / "ds")
    item = dataset[9 + 5]  # recording 1, frame 5
    assert float(item["timestamp"]) == pytest.approx(5 / 30)
    assert abs(float(item[IMAGE_KEYS[3]].mean()) * 255 - (100 + 8 * 5)) < 2
    assert abs(float(item[IMAGE_KEYS[0]].mean()) * 255 - (20 + 8 * 5)) < 2
    np.testing.assert_allclose(item[STATE].numpy()[0], 0.1, rtol=1e-6)
