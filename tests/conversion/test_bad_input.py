"""Damaged raw input: one clear error naming the trial and file, and nothing left at the output path."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import scipy.io

from lerobot_dvrk.core.schema import CAMERAS
from lerobot_dvrk_conversion.convert import convert_release
from lerobot_dvrk_conversion.errors import BadTrialsError, RawDataError
from lerobot_dvrk_conversion.synth import write_synthetic_release
from lerobot_dvrk_conversion.video_io import VideoWriter


@pytest.fixture(scope="module")
def pristine(tmp_path_factory) -> Path:
    return write_synthetic_release(
        tmp_path_factory.mktemp("pristine") / "Data", trials=[1, 2], seed=3, samples=20
    )


@pytest.fixture
def raw(pristine, tmp_path) -> Path:
    copy = tmp_path / "raw" / "Data"
    shutil.copytree(pristine, copy)
    return copy


def _edit_cells(raw: Path, trial: int, edit: Callable[[np.ndarray], None]) -> None:
    path = raw / str(trial) / "Data.mat"
    cells = scipy.io.loadmat(str(path))["Data"]
    edit(cells)
    scipy.io.savemat(str(path), {"Data": cells})


def _short_video(path: Path, frames: int) -> None:
    with VideoWriter(path, 310, 244, 25, "h264") as writer:
        for _ in range(frames):
            writer.write(np.zeros((244, 310, 3), dtype=np.uint8))


def _set_field(trial_cells: np.ndarray, k: int, field: int, value) -> None:
    cell = trial_cells[0, k].copy()
    cell[0, field] = value
    trial_cells[0, k] = cell


DAMAGES: dict[str, tuple[Callable[[Path], None], str, str]] = {
    # name: (damage, file named in the error, words of the problem)
    "missing camera": (lambda r: (r / "2/p2_right.mp4").unlink(), "2/p2_right.mp4", "missing"),
    "extra camera": (
        lambda r: shutil.copy(r / "2/p1_left.mp4", r / "2/p4_left.mp4"),
        "2/p4_left.mp4",
        "unexpected",
    ),
    "truncated mp4": (
        lambda r: (r / "2/p3_left.mp4").write_bytes((r / "2/p3_left.mp4").read_bytes()[:3000]),
        "2/p3_left.mp4",
        "",
    ),
    "not a video": (
        lambda r: (r / "2/p1_right.mp4").write_text("hello"),
        "2/p1_right.mp4",
        "not a readable video",
    ),
    "frame counts differ": (
        lambda r: _short_video(r / "2/p2_left.mp4", 30),
        "2/p2_left.mp4",
        "disagree on frame count",
    ),
    "missing Data.mat": (lambda r: (r / "2/Data.mat").unlink(), "2/Data.mat", "missing"),
    "truncated Data.mat": (
        lambda r: (r / "2/Data.mat").write_bytes((r / "2/Data.mat").read_bytes()[:500]),
        "2/Data.mat",
        "not a readable MATLAB",
    ),
    "foreign Data.mat": (
        lambda r: scipy.io.savemat(str(r / "2/Data.mat"), {"Y_": np.eye(4)}),
        "2/Data.mat",
        "no variable 'Data'",
    ),
    "wrong cell shape": (
        lambda r: _edit_cells(r, 2, lambda c: _set_field(c, 5, 0, np.zeros((5, 1)))),
        "2/Data.mat",
        "sample 5 field a",
    ),
    "NaN": (
        lambda r: _edit_cells(r, 2, lambda c: _set_field(c, 3, 7, np.array([[np.nan, 0.0, 1.0]]))),
        "2/Data.mat",
        "NaN or infinite",
    ),
    "infinite": (
        lambda r: _edit_cells(r, 2, lambda c: _set_field(c, 4, 1, np.full((6, 1), np.inf))),
        "2/Data.mat",
        "NaN or infinite",
    ),
    "not a rotation": (
        lambda r: _edit_cells(r, 2, lambda c: _set_field(c, 6, 3, np.diag([2.0, 2.0, 2.0, 1.0]))),
        "2/Data.mat",
        "not a rotation",
    ),
    "unreadable stereo calibration": (
        lambda r: (r / "stereoParamsP2.mat").write_bytes(b"MATLAB 5.0 garbage" * 10),
        "stereoParamsP2.mat",
        "not a readable MATLAB stereoParameters",
    ),
    "missing eye-to-hand calibration": (
        lambda r: (r / "Eye2HandResult_R2_P3.mat").unlink(),
        "Eye2HandResult_R2_P3.mat",
        "missing",
    ),
}


@pytest.mark.parametrize("name", list(DAMAGES))
def test_damage_gives_one_clear_error_and_no_output(raw, tmp_path, name):
    damage, file, words = DAMAGES[name]
    damage(raw)
    out = tmp_path / "out" / "ds"
    with pytest.raises(RawDataError) as info:
        convert_release(raw, "local/bad", out, vcodec="h264", workers=1)
    message = str(info.value)
    assert file.split("/")[-1] in message and words in message
    if "/" in file:
        assert f"trial {file.split('/')[0]}" in message
    assert not out.exists()
    assert not out.parent.exists() or list(out.parent.iterdir()) == []  # no work folder either


def test_too_few_frames_after_the_start_offset(raw, tmp_path):
    out = tmp_path / "ds"
    with pytest.raises(RawDataError, match=r"trial 1: .*p1_left.mp4: too few video frames after the 2.5 s"):
        convert_release(raw, "local/bad", out, vcodec="h264", start_offsets={1: 2.5})
    assert not out.exists()


def test_unknown_start_offset_then_user_supplied(raw, tmp_path):
    (raw / "2").rename(raw / "77")
    out = tmp_path / "ds"
    with pytest.raises(RawDataError, match=r"trial 77: .*no known video start offset"):
        convert_release(raw, "local/bad", out, vcodec="h264", trials=[77])
    report = convert_release(raw, "local/ok", out, vcodec="h264", trials=[77], start_offsets={77: 1.0})
    assert report.trials == [77] and (out / "meta/info.json").is_file()


def test_output_inside_input_is_refused(raw):
    with pytest.raises(RawDataError, match="inside the input"):
        convert_release(raw, "local/bad", raw / "converted", vcodec="h264")
    assert not (raw / "converted").exists()


def test_skip_bad_converts_the_good_trials_and_lists_the_bad(raw, tmp_path):
    (raw / "1/p3_right.mp4").unlink()
    out = tmp_path / "ds"
    report = convert_release(raw, "local/skip", out, vcodec="h264", skip_bad=True)
    assert report.trials == [2]
    assert list(report.skipped) == [1] and "p3_right.mp4" in report.skipped[1]
    assert "p3_right.mp4" in (out / "README.md").read_text()


def test_existing_dataset_is_never_clobbered_without_overwrite(raw, tmp_path):
    out = tmp_path / "ds"
    convert_release(raw, "local/a", out, vcodec="h264", trials=[1])
    before = (out / "meta/conversion.json").read_text()
    with pytest.raises(FileExistsError, match="--overwrite"):
        convert_release(raw, "local/a", out, vcodec="h264", trials=[2])
    assert (out / "meta/conversion.json").read_text() == before
    convert_release(raw, "local/a", out, vcodec="h264", trials=[2], overwrite=True)
    assert json.loads((out / "meta/conversion.json").read_text())["trials"] == [2]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds", "raw"]


def test_every_bad_trial_is_reported_at_once_before_anything_is_encoded(raw, tmp_path):
    shutil.copytree(raw / "2", raw / "3")
    (raw / "1/p3_right.mp4").unlink()
    _edit_cells(raw, 3, lambda c: _set_field(c, 2, 7, np.array([[np.nan, 0.0, 1.0]])))
    out = tmp_path / "out" / "ds"
    with pytest.raises(BadTrialsError) as info:
        convert_release(raw, "local/bad", out, vcodec="h264", start_offsets={3: 1.0})
    assert sorted(info.value.errors) == [1, 3]
    message = str(info.value)
    assert "trial 1: 1/p3_right.mp4: camera video missing" in message
    assert "trial 3: 3/Data.mat: field h: NaN or infinite value at sample 2" in message
    assert "nothing was encoded" in message and "--skip-bad" in message
    assert not out.parent.exists() or list(out.parent.iterdir()) == []


def _corrupt_last_packets(path: Path, n: int) -> None:
    """Overwrite the payload of the last n video packets: the file still demuxes to every packet (the
    checks before encoding pass), but those frames no longer decode."""
    import av

    with av.open(str(path)) as container:
        packets = [(p.pos, p.size) for p in container.demux(video=0) if p.size > 0][-n:]
    data = bytearray(path.read_bytes())
    for pos, size in packets:
        data[pos : pos + size] = b"\xff" * size
    path.write_bytes(bytes(data))


def test_a_trial_that_fails_while_encoding_keeps_the_finished_ones_for_resume(raw, tmp_path):
    good = (raw / "1/p1_left.mp4").read_bytes()
    original = (raw / "2/p2_left.mp4").read_bytes()
    _corrupt_last_packets(raw / "2/p2_left.mp4", 6)
    out = tmp_path / "ds"
    with pytest.raises(BadTrialsError, match="found while encoding") as info:
        convert_release(raw, "local/bad", out, vcodec="h264", workers=1)
    assert list(info.value.errors) == [2] and "2/p2_left.mp4" in str(info.value)
    work = tmp_path / ".ds.work"
    assert not out.exists() and str(work) in str(info.value)
    finished = sorted(str(p.relative_to(work / "episodes")) for p in (work / "episodes").rglob("*.mp4"))
    # Every video but the bad one is finished; nothing half-written is left (episode 1 is trial 2).
    assert finished == sorted(f"{e:06d}/{c}.mp4" for e in (0, 1) for c in CAMERAS if (e, c) != (1, "p2_left"))
    (raw / "2/p2_left.mp4").write_bytes(original)
    report = convert_release(raw, "local/ok", out, vcodec="h264", workers=1, resume=True)
    assert report.reused == [1] and report.trials == [1, 2] and not work.exists()
    assert (raw / "1/p1_left.mp4").read_bytes() == good


def test_field_g_of_any_height_is_kept(raw, tmp_path):
    """Rows beyond the six cameras: however many, padded to the most any sample has, counted per frame."""
    rows = {0: 6, 1: 11, 2: 7}

    def grow(cells):
        for k, count in rows.items():
            _set_field(cells, k, 6, np.arange(2.0 * count).reshape(count, 2) + 100 * k)

    _edit_cells(raw, 2, grow)
    out = tmp_path / "ds"
    convert_release(raw, "local/g", out, vcodec="h264", workers=1)
    conversion = json.loads((out / "meta/conversion.json").read_text())
    assert conversion["target_pixel_extra_rows"] == 5
    data = pd.concat(pd.read_parquet(p) for p in sorted((out / "data").glob("*/*.parquet")))
    extra = np.stack(data[data["episode_index"] == 1]["observation.target.pixels_extra"].to_numpy())
    assert extra.shape[1] == 2 * 5 + 1
    assert extra[:3, -1].tolist() == [0, 5, 1]
    np.testing.assert_allclose(extra[1, :10], np.arange(12.0, 22.0) + 100)
    np.testing.assert_allclose(extra[2, :2], [212.0, 213.0])
    assert not extra[2, 2:10].any()
