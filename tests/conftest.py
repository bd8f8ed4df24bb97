"""Shared fixtures: synthetic raw trials and their converted dataset, built once per test run."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from lerobot_dvrk.core.thread_scheduling import make_every_thread_ordinary

REPO_ROOT = Path(__file__).resolve().parents[1]


def real_raw_dir() -> Path | None:
    """The real d-lfd `Data/` folder: $DVRK_RAW_DIR, else ../shared/dlfd/Data; None when absent."""
    candidate = Path(os.environ.get("DVRK_RAW_DIR", REPO_ROOT.parent / "shared" / "dlfd" / "Data"))
    return candidate if (candidate / "DatasetSize.csv").is_file() else None


@pytest.fixture(scope="session")
def real_raw() -> Path:
    raw = real_raw_dir()
    if raw is None:
        pytest.skip("real d-lfd data not found (set DVRK_RAW_DIR or place it at ../shared/dlfd/Data)")
    return raw


@pytest.fixture(scope="session")
def synthetic_raw(tmp_path_factory) -> Path:
    """Four short synthetic trials (1..4) in the exact raw layout."""
    from lerobot_dvrk_conversion.synth import write_synthetic_release

    out = tmp_path_factory.mktemp("synthetic") / "Data"
    write_synthetic_release(out, trials=[1, 2, 3, 4], seed=0)
    return out


@pytest.fixture(scope="session")
def synthetic_dataset(synthetic_raw, tmp_path_factory) -> Path:
    """The four synthetic trials converted with h264 (fast to encode); returns the dataset root."""
    from lerobot_dvrk_conversion.convert import convert_release

    root = tmp_path_factory.mktemp("converted") / "dvrk_synthetic"
    convert_release(synthetic_raw, repo_id="local/dvrk_synthetic", root=root, vcodec="h264", workers=2)
    return root


@pytest.fixture(scope="session")
def lstm_checkpoint(synthetic_dataset, tmp_path_factory) -> Path:
    """A dvrk_lstm (helpers.lerobot_cli.LSTM) trained two steps by this venv's lerobot-train on the
    synthetic dataset; returns its pretrained_model folder."""
    from helpers.lerobot_cli import LSTM, train_tiny

    return train_tiny(synthetic_dataset, tmp_path_factory.mktemp("lstm") / "run", *LSTM)


def _ordinary_threads():
    """After each test's set-up, call and tear-down (fixtures of any scope included), every thread of the
    test process runs with ordinary scheduling again. LeRobot's own recording encodes in process, and
    SVT-AV1 turns the encoding thread real-time when run as root (lerobot_dvrk.core.thread_scheduling):
    the threads and processes started afterwards would inherit it, and a real-time thread that
    busy-waits (a torch worker, say) starves the machine."""
    yield
    make_every_thread_ordinary()


pytest_runtest_setup = pytest.hookimpl(wrapper=True)(_ordinary_threads)
pytest_runtest_call = pytest.hookimpl(wrapper=True)(_ordinary_threads)
pytest_runtest_teardown = pytest.hookimpl(wrapper=True)(_ordinary_threads)
