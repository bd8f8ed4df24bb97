"""`lerobot-dvrk` mistakes, each run in a subprocess: exit 2 (usage) or 1 (data), one line on stderr
naming the problem, no traceback, nothing written. And the success lines of synth, convert, validate."""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from lerobot_dvrk import __version__


def lerobot_dvrk(argv: list[str] | str, cwd: Path) -> subprocess.CompletedProcess:
    argv = shlex.split(argv) if isinstance(argv, str) else argv
    # Anything a command writes by default (the Hub cache, results/) would land in `cwd`.
    env = {**os.environ, "HF_LEROBOT_HOME": str(cwd / "hf_lerobot"), "HF_HUB_OFFLINE": "1"}
    return subprocess.run(
        [sys.executable, "-m", "lerobot_dvrk.cli", *map(str, argv)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


def files_under(folder: Path) -> dict[str, int]:
    return {str(p.relative_to(folder)): p.stat().st_size for p in sorted(folder.rglob("*"))}


def assert_one_error_line(result: subprocess.CompletedProcess, prog: str, code: int, *fragments: str) -> None:
    assert "Traceback" not in result.stderr, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"{prog}: error: "), lines[0]
    for fragment in fragments:
        assert fragment in lines[0]
    assert result.returncode == code, result.stderr


@pytest.fixture
def tree(tmp_path) -> Path:
    """Cheap stand-ins: trial folders 1 and 2, an empty and a non-empty folder, a policy folder with a
    config.json and a folder that looks like a dataset (meta/info.json)."""
    for trial in (1, 2):
        (tmp_path / "raw" / str(trial)).mkdir(parents=True)
    (tmp_path / "empty").mkdir()
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "DatasetSize.csv").write_text("40.0\n")
    (tmp_path / "policy").mkdir()
    (tmp_path / "policy" / "config.json").write_text('{"type": "dvrk_cnn"}')
    (tmp_path / "fake_ds" / "meta").mkdir(parents=True)
    (tmp_path / "fake_ds" / "meta" / "info.json").write_text("{}")
    (tmp_path / "notes.txt").write_text("not a folder")
    return tmp_path


CONVERT = "convert --raw-dir raw --repo-id local/x"

MISTAKES = [  # (command line, exit code, what the line must name); run in `tree`
    ("foo", 2, ["unknown command 'foo'", "synth, convert"]),
    ("", 2, ["no command given", "lerobot-dvrk --help"]),
    ("--bogus synth out", 2, ["unrecognized arguments: --bogus"]),
    ("synth out --trials abc", 2, ["--trials", "'abc'", "1-50,52"]),
    ("synth out --trials 0", 2, ["--trials", "at least 1"]),
    ("synth out --trials 0-2", 2, ["'0-2'", "numbered from 1"]),
    ("synth out --trials 3-1", 2, ["'3-1'", "start > end"]),
    ("synth out --samples 0", 2, ["--samples", "above 0"]),
    ("synth full", 2, ["full is not empty", "new or empty folder"]),
    ("synth notes.txt", 2, ["notes.txt is a file"]),
    (f"{CONVERT} --trials 1..2", 2, ["--trials", "'1..2'", "1-50,52"]),
    ("convert --raw-dir missing --repo-id local/x", 2, ["--raw-dir", "missing: no such folder"]),
    ("convert --raw-dir raw", 2, ["required: --repo-id"]),
    ("convert --raw-dir empty --repo-id local/x --root out", 2, ["holds no trial folders"]),
    (f"{CONVERT} --root out --trials 2-4", 2, ["--trials 3-4", "holds trials 1-2"]),
    (f"{CONVERT} --root full", 2, ["full already exists", "--overwrite"]),
    (f"{CONVERT} --root notes.txt --overwrite", 2, ["notes.txt is a file"]),
    (f"{CONVERT} --workers 0", 2, ["--workers", "above 0"]),
    (f"{CONVERT} --start-offset 3", 2, ["TRIAL=SECONDS"]),
    (f"{CONVERT} --offsets-file offsets.csv", 2, ["offsets.csv: no such file"]),
    pytest.param(
        f"{CONVERT} --root out --vcodec foo",
        2,
        ["unknown --vcodec 'foo'", "libsvtav1 or h264"],
        marks=pytest.mark.slow,  # checked against LeRobot's codecs, which load torch first
    ),
    ("validate raw", 2, ["raw is not a LeRobot dataset", "meta/info.json"]),
    ("validate missing", 2, ["missing: no such folder"]),
    ("validate notes.txt", 2, ["notes.txt is not a folder"]),
    ("push raw --repo-id org/name", 2, ["raw is not a LeRobot dataset"]),
    ("evaluate --policy.path empty --dataset.root fake_ds", 2, ["empty holds no config.json"]),
    ("evaluate --policy.path policy --dataset.root raw", 2, ["raw is not a LeRobot dataset"]),
    ("evaluate --policy.path policy --dataset.root fake_ds --camera p9", 2, ["--camera", "'p9'", "p1_left"]),
    ("evaluate --policy.path policy --dataset.root fake_ds --device foo", 2, ["unknown --device 'foo'"]),
    ("train", 2, ["no lerobot-train arguments", "after --"]),
    ("train -- --dataset.root=raw --policy.type=dvrk_lstm", 2, ["raw is not a LeRobot dataset"]),
    ("reproduce", 2, ["give --raw-dir or --dataset.root"]),
    ("reproduce --dataset.root fake_ds --experiments 99", 2, ["no experiment 99", "choose from 1-"]),
    pytest.param(
        "reproduce --dataset.root fake_ds --preset tiny --runs nope",
        2,
        ["--runs", "unknown run(s) ['nope']"],
        marks=pytest.mark.slow,  # the run names come from the experiment plans, which load torch
    ),
]


def _command_line(mistake) -> str:
    return (getattr(mistake, "values", None) or mistake)[0] or "(none)"


@pytest.mark.parametrize("line,code,fragments", MISTAKES, ids=[_command_line(m) for m in MISTAKES])
def test_a_mistake_is_one_line_and_writes_nothing(tree, line, code, fragments):
    before = files_under(tree)
    result = lerobot_dvrk(line, tree)
    command = line.split(" ")[0]  # a mistake before the command name is the top level's
    known = command in ("synth", "convert", "validate", "push", "train", "evaluate", "reproduce")
    assert_one_error_line(result, f"lerobot-dvrk {command}" if known else "lerobot-dvrk", code, *fragments)
    assert files_under(tree) == before


def test_debug_shows_the_traceback_first(tree):
    result = lerobot_dvrk("--debug synth full", tree)
    assert result.returncode == 2
    assert result.stderr.startswith("Traceback") and "UsageError" in result.stderr
    assert result.stderr.splitlines()[-1].startswith("lerobot-dvrk synth: error: full is not empty")


def test_version(tmp_path):
    result = lerobot_dvrk("--version", tmp_path)
    assert (result.returncode, result.stdout, result.stderr) == (0, f"lerobot-dvrk {__version__}\n", "")


@pytest.fixture(scope="module")
def release(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess, subprocess.CompletedProcess]:
    """Two tiny synthetic trials written and converted by the commands themselves."""
    base = tmp_path_factory.mktemp("cli")
    synth = lerobot_dvrk("synth Data --trials 2 --samples 8", base)
    assert synth.returncode == 0, synth.stderr
    convert = lerobot_dvrk("convert --raw-dir Data --repo-id local/tiny --root dataset --vcodec h264", base)
    assert convert.returncode == 0, convert.stderr
    return base, synth, convert


@pytest.mark.slow
def test_synth_and_convert_end_in_a_summary_line(release):
    base, synth, convert = release
    assert synth.stdout.startswith("wrote 2 synthetic trials in ")
    assert synth.stdout.rstrip().endswith("B)") and len(synth.stdout.splitlines()) == 1
    assert (
        convert.stdout.startswith("converted 2 trials, 16 frames in ")
        and f"{base / 'dataset'} (" in convert.stdout
    )
    assert not list(base.glob(".*"))  # no work folder or partial release left


@pytest.mark.slow
def test_a_quiet_conversion_prints_nothing_on_stderr(release):
    """No bar, and none of FFmpeg's notes (the encoders' banners, the faststart pass of each joined video)."""
    base, _, _ = release
    quiet = lerobot_dvrk(
        "--quiet convert --raw-dir Data --repo-id local/q --root quiet --vcodec libsvtav1", base
    )
    assert quiet.returncode == 0 and quiet.stderr == "", quiet.stderr
    assert quiet.stdout.startswith("converted 2 trials")


@pytest.mark.slow
def test_validate_ends_in_a_summary_line(release):
    base, _, _ = release
    result = lerobot_dvrk("validate dataset --packets-only", base)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("valid: 2 episodes, 16 frames, packets checked in ")


@pytest.mark.slow
def test_a_trial_the_dataset_does_not_hold(release, tree):
    base, _, _ = release
    line = f"evaluate --policy.path policy --dataset.root {base / 'dataset'} --episodes 2-7"
    before = files_under(tree)
    result = lerobot_dvrk(line, tree)
    assert_one_error_line(result, "lerobot-dvrk evaluate", 2, "--episodes 3-7", "holds trials 1-2")
    assert files_under(tree) == before


@pytest.mark.slow
def test_bad_raw_data_is_the_converters_one_line(release, tmp_path):
    base, _, _ = release
    raw = tmp_path / "Data"
    shutil.copytree(base / "Data", raw)
    (raw / "1" / "Data.mat").write_bytes(b"not a MATLAB file")
    before = files_under(tmp_path)
    line = "convert --raw-dir Data --repo-id local/tiny --root out --vcodec h264 --workers 1"
    result = lerobot_dvrk(line, tmp_path)
    assert "Traceback" not in result.stderr and result.returncode == 1, result.stderr
    head, *trials = result.stderr.strip().splitlines()
    assert (
        head.startswith("lerobot-dvrk convert: error: ") and "1 bad trial(s)" in head and "--skip-bad" in head
    )
    assert trials == [
        "  trial 1: 1/Data.mat: not a readable MATLAB v5 file " + trials[0].split("file ", 1)[1]
    ]
    assert files_under(tmp_path) == before
