"""Synthetic trials, the bags a dVRK would have recorded of them in each format, and their conversions."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers.bags import (
    COMPRESSED,
    FORMATS,
    REPO,
    TRIALS,
    TrialRecording,
    bag_path,
    trial_recording,
    write_bag,
)

from lerobot_dvrk_conversion.synth import write_synthetic_release


@pytest.fixture(scope="session")
def bag_release(tmp_path_factory) -> Path:
    """Two short synthetic trials, the source of every bag of these tests."""
    return write_synthetic_release(
        tmp_path_factory.mktemp("bag_release") / "Data", trials=list(TRIALS), samples=30
    )


@pytest.fixture(scope="session")
def recordings(bag_release) -> dict[tuple[int, bool], TrialRecording]:
    """(trial, compressed images) -> what a dVRK publishes while recording it (100 Hz kinematics)."""
    return {(t, c): trial_recording(bag_release, t, compressed=c) for t in TRIALS for c in (False, True)}


@pytest.fixture(scope="session")
def bag_folders(recordings, tmp_path_factory) -> dict[str, Path]:
    """Format -> a folder holding one bag per trial in that format."""
    folders = {}
    for fmt in FORMATS:
        folder = tmp_path_factory.mktemp(f"bags_{fmt}")
        for trial in TRIALS:
            write_bag(
                bag_path(folder, f"trial-{trial}", fmt), fmt, recordings[trial, COMPRESSED[fmt]].bag_streams()
            )
        folders[fmt] = folder
    return folders


@pytest.fixture(scope="session")
def converted(bag_folders, tmp_path_factory) -> dict[str, Path]:
    """Format -> the dataset `convert_bags` makes of its folder (h264, two workers)."""
    from lerobot_dvrk_conversion.bags.convert import convert_bags

    out = tmp_path_factory.mktemp("bag_datasets")
    return {
        fmt: convert_bags(folder, REPO, out / fmt, vcodec="h264", workers=2).root
        for fmt, folder in bag_folders.items()
    }
