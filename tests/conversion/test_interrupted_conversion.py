"""A conversion killed mid-encoding leaves the output untouched; the same command completes it, and
repeated conversions give identical tabular content."""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from lerobot_dvrk_conversion.episode import TrialVideo
from lerobot_dvrk_conversion.validate import validate_dataset


def _table_hash(root: Path) -> str:
    digest = hashlib.sha256()
    for path in sorted((root / "data").glob("*/*.parquet")):
        frame = pd.read_parquet(path)
        digest.update(pd.util.hash_pandas_object(frame.map(str), index=True).to_numpy().tobytes())
    return digest.hexdigest()


def _convert_cmd(raw: Path, root: Path, *extra: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "lerobot_dvrk.cli",
        "convert",
        "--raw-dir",
        str(raw),
        "--repo-id",
        "local/dvrk_synthetic",
        "--root",
        str(root),
        "--vcodec",
        "h264",
        "--workers",
        "2",
        *extra,
    ]


def _kill_during_encoding(raw: Path, root: Path) -> bool:
    """Start a conversion into `root` and SIGKILL it, encoders included, the moment its first video is on
    disk; False when it finished first (the poll missed every video), whatever the machine's speed."""
    work = root.with_name(f".{root.name}.work")
    proc = subprocess.Popen(
        _convert_cmd(raw, root),
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 600  # a guard against a hang only
    while not list((work / "episodes").glob("*/*.mp4")) and proc.poll() is None:
        assert time.monotonic() < deadline, "the conversion wrote no video"
        time.sleep(0.01)
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    return not root.exists()


@pytest.mark.slow
def test_sigkill_during_encoding_then_resume(synthetic_raw, synthetic_dataset, tmp_path):
    for attempt in range(3):
        root = tmp_path / f"killed{attempt}"
        if _kill_during_encoding(synthetic_raw, root):
            break
        assert validate_dataset(root).problems == []  # it finished before the kill: complete
    else:
        pytest.fail("the conversion finished before its first video was seen, three times")
    work = root.with_name(f".{root.name}.work")
    assert work.exists()  # the output untouched, the work kept for --resume

    subprocess.run(
        _convert_cmd(synthetic_raw, root, "--resume"), check=True, capture_output=True, timeout=600
    )
    assert validate_dataset(root).problems == []
    assert not work.exists()
    # The resumed run equals an uninterrupted one: same tabular data, same frames per video.
    assert _table_hash(root) == _table_hash(synthetic_dataset)
    for name in ("meta/calibration.json",):
        assert (root / name).read_text() == (synthetic_dataset / name).read_text()
    lengths = pd.read_parquet(next((root / "meta/episodes").glob("*/*.parquet")))["length"].tolist()
    reference = pd.read_parquet(next((synthetic_dataset / "meta/episodes").glob("*/*.parquet")))[
        "length"
    ].tolist()
    assert lengths == reference


def test_resume_reuses_a_finished_video_only_when_its_inputs_match(synthetic_raw, tmp_path):
    from lerobot_dvrk_conversion.convert import _fingerprint
    from lerobot_dvrk_conversion.encode import CameraJob, encode_camera
    from lerobot_dvrk_conversion.episode import inspect_trial
    from lerobot_dvrk_conversion.raw_layout import TrialFiles, read_start_offsets

    files = TrialFiles(1, Path(shutil.copytree(synthetic_raw / "1", tmp_path / "raw" / "1")))
    raw = inspect_trial(files, read_start_offsets(synthetic_raw)[1], None)
    source = TrialVideo(1, files.video("p1_left"), raw.frame_indices, raw.source_frame_count)

    def job(vcodec: str, extra_rows: int) -> CameraJob:
        fingerprint = {**_fingerprint(files, raw, extra_rows), "vcodec": vcodec}
        return CameraJob(source, tmp_path / "work" / "p1_left.mp4", vcodec, 25, fingerprint)

    assert not job("h264", 3).is_done()
    encode_camera(job("h264", 3))
    assert job("h264", 3).is_done()
    assert job("h264", 3).stats()["count"].tolist() == [len(raw.frame_indices)]
    assert not job("libsvtav1", 3).is_done()  # another codec
    assert not job("h264", 4).is_done()  # another layout of field g (another trial selection)
    files.video("p1_left").touch()  # the source changed since
    assert not job("h264", 3).is_done()
