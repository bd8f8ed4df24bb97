"""The converter on synthetic trials: contents, sync, videos, calibration and LeRobot loading."""

import json
import shutil

import av
import numpy as np
import pytest
from helpers.conversion_checks import (
    assert_frames_match_source,
    assert_vectors_match_raw,
    episode_rows,
    episodes,
)

from lerobot_dvrk.core.lerobot_compat.datasets import LeRobotDataset
from lerobot_dvrk.core.schema import (
    CAMERAS,
    IMAGE_KEYS,
    STATE,
    calibration_pose_key,
    camera_slice,
    vector_features,
)
from lerobot_dvrk_conversion.card import FEATURE_TABLE_HEADER, render_card
from lerobot_dvrk_conversion.metadata import authors_splits
from lerobot_dvrk_conversion.raw_layout import read_start_offsets
from lerobot_dvrk_conversion.validate import validate_dataset
from lerobot_dvrk_conversion.video_io import iter_frames

REPO = "local/dvrk_synthetic"


def test_one_episode_per_trial_with_metadata(synthetic_dataset):
    eps = episodes(synthetic_dataset)
    assert eps["trial"].tolist() == [1, 2, 3, 4]
    assert set(eps["split"]) == {"train"}
    assert eps["episode_index"].tolist() == [0, 1, 2, 3]


@pytest.mark.parametrize("trial", [1, 4])
def test_vectors_equal_the_robot_log(synthetic_dataset, synthetic_raw, trial):
    assert_vectors_match_raw(synthetic_dataset, synthetic_raw, trial)


def test_frames_are_the_synced_source_frames(synthetic_dataset, synthetic_raw):
    assert_frames_match_source(synthetic_dataset, REPO, synthetic_raw, 2, "p2_left", [0, 7, 20], min_psnr=30)


def _red_pixels(rgb: np.ndarray) -> int:
    rgb = rgb.astype(int)
    return int(((rgb[..., 0] > 150) & (rgb[..., 1] < 90) & (rgb[..., 2] < 90)).sum())


def test_first_frame_is_the_one_where_logging_starts(synthetic_dataset, synthetic_raw):
    """Off-by-one check: the cross appears at the start offset: frame 0 shows it, the frame before not."""
    ds = LeRobotDataset(REPO, root=synthetic_dataset)
    ep, _ = episode_rows(synthetic_dataset, 3)
    stored = (ds[int(ep["dataset_from_index"])][IMAGE_KEYS[0]].permute(1, 2, 0).numpy() * 255).round()
    first = int(np.floor(read_start_offsets(synthetic_raw)[3] * 25 + 1e-9))
    source = list(iter_frames(synthetic_raw / "3" / f"{CAMERAS[0]}.mp4"))
    assert _red_pixels(source[first - 1]) == 0 < _red_pixels(source[first])
    assert _red_pixels(stored) > 0.5 * _red_pixels(source[first])


def test_validation_passes_and_counts_every_video_frame(synthetic_dataset):
    for decode_all in (True, False):
        validation = validate_dataset(synthetic_dataset, REPO, decode_all=decode_all)
        assert (validation.problems, validation.notes) == ([], [])


def _drop_last_packets(path, n: int) -> None:
    """Rewrite an mp4 without its last n packets (a well-formed file that lacks frames)."""
    copy = path.with_name("short.mp4")
    with av.open(str(path)) as src, av.open(str(copy), "w") as dst:
        stream = src.streams.video[0]
        out = dst.add_stream_from_template(stream)
        packets = [p for p in src.demux(stream) if p.pts is not None]
        for packet in packets[:-n]:
            packet.stream = out
            dst.mux(packet)
    copy.replace(path)


@pytest.mark.parametrize("decode_all", [True, False])
def test_validation_catches_missing_and_truncated_video_frames(synthetic_dataset, tmp_path, decode_all):
    root = tmp_path / "copy"
    shutil.copytree(synthetic_dataset, root)
    videos = sorted((root / "videos").rglob("*.mp4"))
    _drop_last_packets(videos[0], 3)
    truncated = videos[-1].read_bytes()
    videos[-1].write_bytes(truncated[: len(truncated) // 2])
    problems = "\n".join(validate_dataset(root, REPO, decode_all=decode_all).problems)
    assert "(trial 4) decodes to" in problems and "expected" in problems
    assert str(videos[-1].relative_to(root)) in problems


def test_loading_gives_six_images_and_all_vectors(synthetic_dataset):
    ds = LeRobotDataset(REPO, root=synthetic_dataset)
    item = ds[len(ds) - 1]
    for key in IMAGE_KEYS:
        assert tuple(item[key].shape) == (3, 244, 310)
    extra_rows = json.loads((synthetic_dataset / "meta/conversion.json").read_text())[
        "target_pixel_extra_rows"
    ]
    for feature in vector_features(extra_rows):  # LeRobot hands a 1-d feature over as a scalar
        expected = (len(feature.names),) if len(feature.names) > 1 else ()
        assert tuple(item[feature.key].shape) == expected, feature.key
    assert ds.meta.features[STATE]["names"] == ["x", "y", "z", "qx", "qy", "qz", "qw"]


def test_delta_timestamps_window(synthetic_dataset):
    window = {STATE: [-0.12, -0.08, -0.04, 0.0], "action": [0.0], IMAGE_KEYS[2]: [-0.04, 0.0]}
    ds = LeRobotDataset(REPO, root=synthetic_dataset, delta_timestamps=window)
    item = ds[10]
    assert tuple(item[STATE].shape) == (4, 7)
    assert tuple(item[IMAGE_KEYS[2]].shape) == (2, 3, 244, 310)
    plain = LeRobotDataset(REPO, root=synthetic_dataset)
    np.testing.assert_allclose(item[STATE][-1].numpy(), plain[10][STATE].numpy())
    np.testing.assert_allclose(item[STATE][0].numpy(), plain[7][STATE].numpy())


def test_calibration_travels_as_json_and_per_frame_features(synthetic_dataset, synthetic_raw):
    calib = json.loads((synthetic_dataset / "meta/calibration.json").read_text())
    assert sorted(calib["cameras"]) == sorted(CAMERAS)
    y = np.array(calib["cameras"]["p2_left"]["pose_in_base_mm"]["arm2"])
    _, rows = episode_rows(synthetic_dataset, 1)
    pose = np.stack(rows[calibration_pose_key("arm2")].to_numpy())[0, camera_slice("p2_left", 7)]
    np.testing.assert_allclose(pose[:3], y[:3, 3] / 1000, rtol=1e-5)


def _card_table(card: str) -> dict[str, list[str]]:
    """The card's feature table parsed back: key -> [dim, raw source, unit, content]."""
    lines = card[card.index(FEATURE_TABLE_HEADER) :].splitlines()[2:]
    rows = [line.strip("|").split(" | ") for line in lines[: next(i for i, s in enumerate(lines) if not s)]]
    return {cells[0].strip().strip("`"): [c.strip() for c in cells[1:]] for cells in rows}


def test_card_describes_every_feature_the_dataset_has(synthetic_dataset):
    """The feature table, read back from the card, names each vector with its dimension, source and unit."""
    card = (synthetic_dataset / "README.md").read_text()
    info = json.loads((synthetic_dataset / "meta/info.json").read_text())
    table = _card_table(card)
    extra_rows = json.loads((synthetic_dataset / "meta/conversion.json").read_text())[
        "target_pixel_extra_rows"
    ]
    vectors = {f.key: info["features"][f.key] for f in vector_features(extra_rows)}
    assert set(table) == set(vectors) and len(table) > 10
    for key, (dim, source, unit, content) in table.items():
        assert int(dim) == vectors[key]["shape"][0], key
        assert source and unit and content, key
    assert table["observation.target.position"][2] == "mm" and table[STATE][2].startswith("m")
    assert table["observation.arm2.setpoint"][1] == "f at t-1 (d at t = 0)"


def test_card_says_where_the_data_comes_from(synthetic_dataset, tmp_path):
    card = (synthetic_dataset / "README.md").read_text()
    assert "**Synthetic data.**" in card and "- synthetic" in card.split("---")[1]
    assert str(synthetic_dataset.parent) not in card  # no local path
    real = json.loads((synthetic_dataset / "meta/conversion.json").read_text())
    real["source"] = {
        "synthetic": False,
        "repository": "https://github.com/imanlab/d-lfd",
        "commit": "ab" * 20,
    }
    copy = tmp_path / "real"
    copy.mkdir()
    (copy / "meta").mkdir()
    (copy / "meta/conversion.json").write_text(json.dumps(real))
    (copy / "meta/info.json").write_bytes((synthetic_dataset / "meta/info.json").read_bytes())
    rendered = render_card(copy, "org/dvrk")
    assert "Synthetic" not in rendered and f"commit `{'ab' * 20}`" in rendered


def test_splits_follow_the_authors_trials():
    assert authors_splits([1, 2, 3]) == {"train": "0:3"}
    assert authors_splits([49, 50, 51, 60]) == {"train": "0:2", "test": "2:4"}
    assert authors_splits([55]) == {"test": "0:1"}


def test_info_json_splits_match_the_episodes(synthetic_dataset):
    info = json.loads((synthetic_dataset / "meta/info.json").read_text())
    assert info["splits"] == {"train": "0:4"}
