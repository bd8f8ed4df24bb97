"""`lerobot-dvrk convert-bags`: its mistakes (exit 2, one line, nothing written), its bad bags (exit 1,
a line per bag), and a whole run in a subprocess with its summary line."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from helpers.bags import REPO

from lerobot_dvrk.cli import main


def _run(capsys, *argv) -> tuple[int, str, str]:
    code = main(["--quiet", "convert-bags", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--topic", "arm3.measured_cp=/x"], "unknown stream 'arm3.measured_cp'"),
        (["--camera", "p7_left=/x"], "unknown stream 'camera.p7_left'"),
        (["--topic", "arm2.servo_cp"], "expected NAME=TOPIC"),
        (["--typestore", "ros9"], "unknown type store 'ros9'"),
        (
            ["--reference-camera", "p3_left", "--camera", "p3_left="],
            "--reference-camera p3_left: no bag records",
        ),
        (["--vcodec", "mpeg2"], "unknown --vcodec 'mpeg2'"),
        (["--fps", "30"], "--fps 30: the dataset writer encodes videos at 25 fps only"),
    ],
)
def test_a_wrong_command_line_is_one_line_and_exit_2(bag_folders, tmp_path, capsys, extra, words):
    root = tmp_path / "out"
    code, out, err = _run(capsys, "--bags", bag_folders["ros1"], "--repo-id", REPO, "--root", root, *extra)
    assert code == 2, err
    assert err.startswith("lerobot-dvrk convert-bags: error: ") and len(err.strip().splitlines()) == 1
    assert words in err
    assert not root.exists()


def test_an_existing_output_is_never_replaced_without_overwrite(bag_folders, tmp_path, capsys):
    root = tmp_path / "out"
    root.mkdir()
    (root / "keep.txt").write_text("mine")
    code, _, err = _run(capsys, "--bags", bag_folders["ros1"], "--repo-id", REPO, "--root", root)
    assert code == 2 and "already exists: pass --overwrite" in err
    assert [p.name for p in root.iterdir()] == ["keep.txt"]


def test_bad_bags_exit_1_with_a_line_per_bag(recordings, tmp_path, capsys):
    from helpers.bags import truncate, write_bag

    folder = tmp_path / "bags"
    folder.mkdir()
    for name in ("one.bag", "two.bag"):
        write_bag(folder / name, "ros1", recordings[1, False].bag_streams())
        truncate(folder / name)
    code, _, err = _run(capsys, "--bags", folder, "--repo-id", REPO, "--root", tmp_path / "out")
    lines = err.strip().splitlines()
    assert code == 1 and "Traceback" not in err
    assert lines[
        0
    ] == f"lerobot-dvrk convert-bags: error: 2 bad bag(s) in {folder} (nothing was encoded; fix " + (
        "them, or pass --skip-bad to convert the rest):"
    )
    assert [line.split(":")[0] for line in lines[1:]] == ["  one.bag", "  two.bag"]
    assert all(": cannot be read (ReaderError: " in line for line in lines[1:])
    assert not (tmp_path / "out").exists() and sorted(p.name for p in tmp_path.iterdir()) == ["bags"]


@pytest.mark.slow
def test_a_folder_of_bags_converts_in_a_subprocess_with_one_summary_line(bag_folders, tmp_path):
    root = tmp_path / "dataset"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "HF_HUB_OFFLINE": "1"}
    args = [
        "--bags",
        bag_folders["mcap"],
        "--repo-id",
        REPO,
        "--root",
        root,
        "--vcodec",
        "h264",
        "--workers",
        "2",
    ]
    done = subprocess.run(
        [sys.executable, "-m", "lerobot_dvrk.cli", "convert-bags", *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    (line,) = done.stdout.strip().splitlines()
    assert (
        line.startswith("converted 2 bags, ") and " frames, 6 cameras in " in line and f": {root} (" in line
    )
    assert done.stderr == ""  # no progress bars without a terminal, no warnings
    assert (root / "meta" / "bags.json").is_file()
