"""The converter's statistics equal what the installed LeRobot computes for the same data."""

from __future__ import annotations

import numpy as np
import pytest

from lerobot_dvrk.core.lerobot_compat.datasets import (
    aggregate_stats,
    auto_downsample_height_width,
    get_feature_stats,
    sample_indices,
)
from lerobot_dvrk_conversion.image_stats import ImageStats
from lerobot_dvrk_conversion.stats import aggregate, downsample, vector_stats
from lerobot_dvrk_conversion.stats import sample_indices as our_sample_indices

RNG = np.random.default_rng(0)


def _assert_stats_equal(ours: dict, theirs: dict, rtol: float = 1e-9) -> None:
    assert set(ours) == set(theirs)
    for key, value in theirs.items():
        assert np.shape(ours[key]) == np.shape(value), key
        if key == "count":
            np.testing.assert_array_equal(ours[key], value)
        else:
            np.testing.assert_allclose(ours[key], value, rtol=rtol, atol=1e-12, err_msg=key)


@pytest.mark.parametrize(
    "values",
    [
        RNG.normal(0, 1, (200, 7)).astype(np.float32),
        RNG.normal(0.05, 1e-4, (37, 3)).astype(np.float32),  # a narrow range, as arm positions in metres
        np.concatenate([np.zeros((1, 1)), np.ones((40, 1))]).astype(np.float32),  # a 0/1 flag
        np.full((12, 2), 27, dtype=np.int64),  # constant, as a trial number
        RNG.normal(0, 1, (1, 4)).astype(np.float32),  # one frame: LeRobot's quantiles are the mean
    ],
    ids=["normal", "narrow", "flag", "constant", "one-frame"],
)
def test_vector_stats_are_lerobots(values):
    """LeRobot given float64 values: releases before 0.7 accumulate float32 data in float32, whose std of
    a narrow range (positions in metres) is off by percent; the converter computes the float64 value."""
    theirs = get_feature_stats(values.astype(np.float64), axis=0, keepdims=values.ndim == 1)
    _assert_stats_equal(vector_stats(values), theirs)


def test_one_dimensional_columns_give_one_value_per_stat():
    """LeRobot's default columns (timestamp, index...) are plain numbers: stats of shape (1,)."""
    values = np.arange(50, dtype=np.int64)
    ours = vector_stats(values)
    _assert_stats_equal(ours, get_feature_stats(values, axis=0, keepdims=True))
    assert ours["mean"].shape == (1,)


@pytest.mark.parametrize("n", [1, 5, 99, 100, 101, 180, 5000])
def test_frames_sampled_for_image_stats_are_lerobots(n):
    assert our_sample_indices(n) == sample_indices(n)


@pytest.mark.parametrize("shape", [(3, 244, 310), (3, 480, 640), (3, 299, 120), (3, 310, 244)])
def test_downsampling_is_lerobots(shape):
    image = RNG.integers(0, 256, shape, dtype=np.uint8)
    np.testing.assert_array_equal(downsample(image), auto_downsample_height_width(image))


@pytest.mark.parametrize(
    "frames",
    [
        RNG.integers(0, 256, (5, 3, 24, 31), dtype=np.uint8),
        RNG.integers(90, 94, (3, 3, 12, 10), dtype=np.uint8),  # narrow range
        np.full((2, 3, 6, 5), 17, dtype=np.uint8),  # min == max in every channel
        RNG.normal(120, 50, (40, 3, 61, 77)).clip(0, 255).astype(np.uint8),
    ],
    ids=["uniform", "narrow", "constant", "image-like"],
)
def test_image_stats_are_lerobots(frames):
    """Against LeRobot's stats of the same pixels, divided by 255 as its episode stats store them (the
    pixels given as floats, so that no release squares them in uint8)."""
    stats = ImageStats()
    for frame in frames:
        stats.add(frame)
    ours = stats.result(num_frames=123)
    theirs = get_feature_stats(frames.astype(np.float64), axis=(0, 2, 3), keepdims=True)
    theirs = {k: v if k == "count" else np.squeeze(v, axis=0) / 255.0 for k, v in theirs.items()}
    theirs["count"] = np.array([123])
    _assert_stats_equal(ours, theirs, rtol=1e-9)


def test_image_stats_reject_other_layouts():
    with pytest.raises(ValueError, match="uint8"):
        ImageStats().add(np.zeros((3, 4, 4), dtype=np.float32))
    with pytest.raises(ValueError, match=r"\(3, H, W\)"):
        ImageStats().add(np.zeros((4, 4, 3), dtype=np.uint8))
    with pytest.raises(ValueError, match="two pixels"):
        ImageStats().result(1)


def test_dataset_stats_combine_episodes_as_lerobot_does():
    episodes = []
    for n in (30, 55, 41):
        vectors = RNG.normal(RNG.normal(), 1, (n, 7)).astype(np.float32)
        frames = RNG.integers(0, 256, (4, 3, 8, 8), dtype=np.uint8)
        image = ImageStats()
        for frame in frames:
            image.add(frame)
        episodes.append({"state": vector_stats(vectors), "camera": image.result(n)})
    ours, theirs = aggregate(episodes), aggregate_stats(episodes)
    for key in ("state", "camera"):
        _assert_stats_equal(ours[key], theirs[key])
