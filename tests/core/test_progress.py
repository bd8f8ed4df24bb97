"""The shared progress bar and summary line: silent off a terminal or when quiet, readable figures."""

from __future__ import annotations

import io
import os
import time

import pytest

from lerobot_dvrk.core import progress as progress_module
from lerobot_dvrk.core.progress import format_duration, format_size, progress, set_quiet, summary


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.fixture
def loud(monkeypatch) -> None:
    monkeypatch.setattr(progress_module, "_quiet", False)
    monkeypatch.setenv("TQDM_DISABLE", "")  # recorded, so that set_quiet's setting is undone
    monkeypatch.delenv("TQDM_DISABLE")


def test_a_bar_shows_on_a_terminal_unless_quiet(loud, monkeypatch):
    monkeypatch.setattr("sys.stderr", Terminal())
    with progress(range(3), "decode", unit="camera") as bar:
        assert not bar.disable and list(bar) == [0, 1, 2]
    set_quiet(True)
    assert progress(range(3), "decode").disable and os.environ["TQDM_DISABLE"] == "1"


def test_no_bar_off_a_terminal(loud, monkeypatch):
    monkeypatch.setattr("sys.stderr", io.StringIO())  # a pipe or a log file
    with progress(desc="evaluate", total=2) as bar:
        assert bar.disable
        bar.update(2)


def test_summary_line(tmp_path, monkeypatch):
    (tmp_path / "a.bin").write_bytes(b"x" * 1500)
    monkeypatch.setattr(time, "monotonic", lambda: 1000.0)  # the clock stands still: any machine's speed
    line = summary("converted 2 trials", 1000.0 - 75, tmp_path)
    assert line == f"converted 2 trials in 1 min 15 s: {tmp_path} (1.5 kB)"
    assert summary("done", 1000.0 - 0.04) == "done in 0.0 s"


@pytest.mark.parametrize(
    "seconds,text", [(3.21, "3.2 s"), (41.4, "41 s"), (723, "12 min 3 s"), (7500, "2 h 05 min")]
)
def test_format_duration(seconds, text):
    assert format_duration(seconds) == text


@pytest.mark.parametrize(
    "size,text", [(512, "512 B"), (35_200_000, "35.2 MB"), (2_500_000_000_000, "2.5 TB")]
)
def test_format_size(size, text):
    assert format_size(size) == text
