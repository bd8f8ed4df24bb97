"""The time rules on made-up stamps: the grid's anchor, the hold rule, the episode's span, gaps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lerobot_dvrk_conversion.bags.errors import BagError
from lerobot_dvrk_conversion.bags.timeline import NS, Read, anchor_offset, build_timeline

MS = 1_000_000
BAG = Path("run.mcap")
TOPICS = {"camera": "/cam", "pose": "/pose", "command": "/servo"}
READS = [Read("camera"), Read("pose"), Read("command", 1)]


def _stamps(n: int, period_ns: int, jitter_ns: int, seed: int, start: int = 10 * NS) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.sort(start + np.arange(n) * period_ns + rng.integers(-jitter_ns, jitter_ns + 1, n))


@pytest.mark.parametrize("seed", range(5))
def test_a_camera_at_the_grid_rate_has_each_frame_used_once_whatever_its_jitter(seed):
    camera = _stamps(200, 40 * MS, 15 * MS, seed)  # jitter up to 15 ms of a 40 ms period
    stamps = {
        "camera": camera,
        "pose": _stamps(800, 10 * MS, 2 * MS, seed + 1, 9 * NS),
        "command": camera + 3 * MS,
    }
    timeline = build_timeline(BAG, stamps, TOPICS, READS, "camera", 25, 100 * MS)
    shown = timeline.held[Read("camera")]
    assert np.array_equal(np.diff(shown), np.ones(len(shown) - 1))
    assert timeline.reference_counts == {
        "used_once": len(shown),
        "held_for_several_frames": 0,
        "never_shown": 0,
    }
    assert (camera[shown] <= timeline.times_ns).all()
    assert (camera[shown + 1] > timeline.times_ns).all() if shown[-1] + 1 < len(camera) else True
    assert np.array_equal(np.diff(timeline.times_ns), np.full(len(shown) - 1, 40 * MS))


def test_the_anchor_is_the_smallest_offset_that_shows_every_frame_once():
    camera = 10 * NS + np.arange(50) * 40 * MS
    camera[7] += 6 * MS  # the latest frame: the grid must wait 6 ms for it
    assert anchor_offset(camera, 25) == 6 * MS
    assert anchor_offset(10 * NS + np.arange(50) * 40 * MS, 25) == 0


def test_every_read_holds_the_last_sample_at_or_before_its_time_never_a_later_one():
    rng = np.random.default_rng(3)
    pose = np.sort(10 * NS + rng.integers(0, 4 * NS, 600))
    command = np.sort(10 * NS + rng.integers(0, 4 * NS, 600))
    camera = 10 * NS + np.arange(100) * 40 * MS
    timeline = build_timeline(
        BAG, {"camera": camera, "pose": pose, "command": command}, TOPICS, READS, "camera", 25, 200 * MS
    )
    for read, series in ((Read("pose"), pose), (Read("command", 1), command)):
        times = timeline.times_ns + read.ahead * 40 * MS
        held = timeline.held[read]
        expected = [max(i for i in range(len(series)) if series[i] <= t) for t in times]
        assert held.tolist() == expected


def test_frames_before_every_stream_starts_or_after_one_ends_are_left_out():
    camera = 10 * NS + np.arange(100) * 40 * MS  # 10.00 .. 13.96 s
    pose = 11 * NS + np.arange(200) * 10 * MS  # 11.00 .. 12.99 s
    command = 10 * NS + np.arange(400) * 10 * MS  # 10.00 .. 13.99 s
    timeline = build_timeline(
        BAG, {"camera": camera, "pose": pose, "command": command}, TOPICS, READS, "camera", 25, 100 * MS
    )
    assert timeline.times_ns[0] == 11 * NS and timeline.frames_before == 25
    assert timeline.times_ns[-1] <= pose[-1]
    assert timeline.times_ns[-1] + 40 * MS > pose[-1]


def test_a_command_is_read_at_the_next_frame_so_the_last_frame_needs_one_after_it():
    camera = 10 * NS + np.arange(100) * 40 * MS
    pose = 10 * NS + np.arange(400) * 10 * MS
    command = 10 * NS + np.arange(200) * 10 * MS  # ends at 11.99 s
    timeline = build_timeline(
        BAG, {"camera": camera, "pose": pose, "command": command}, TOPICS, READS, "camera", 25, 100 * MS
    )
    assert timeline.times_ns[-1] + 40 * MS <= command[-1] < timeline.times_ns[-1] + 80 * MS


def test_a_gap_in_a_stream_is_an_error_naming_its_topic_and_time():
    camera = 10 * NS + np.arange(100) * 40 * MS
    pose = 10 * NS + np.arange(400) * 10 * MS
    pose = np.concatenate([pose[:150], pose[180:]])  # 0.3 s lost from 11.50 s
    with pytest.raises(BagError) as caught:
        build_timeline(
            BAG, {"camera": camera, "pose": pose, "command": pose}, TOPICS, READS, "camera", 25, 100 * MS
        )
    error = caught.value
    assert error.bag == "run.mcap" and error.topic in ("/pose", "/servo")
    assert "gap in the recording" in error.problem and "--max-age 0.1 s" in error.problem
    assert "at 1.6" in error.problem  # the first frame whose held sample is older than 0.1 s


def test_streams_that_never_overlap_are_an_error():
    camera = 10 * NS + np.arange(50) * 40 * MS
    pose = 20 * NS + np.arange(50) * 10 * MS
    with pytest.raises(BagError, match="never all recorded at once: /pose starts at 10.000 s"):
        build_timeline(
            BAG, {"camera": camera, "pose": pose, "command": pose}, TOPICS, READS, "camera", 25, 100 * MS
        )


def test_a_grid_of_30_fps_keeps_to_whole_nanoseconds_without_drift():
    camera = 10 * NS + (np.arange(301) * NS) // 30
    pose = 10 * NS + np.arange(1100) * 10 * MS
    timeline = build_timeline(
        BAG, {"camera": camera, "pose": pose, "command": pose}, TOPICS, READS, "camera", 30, 100 * MS
    )
    assert (
        timeline.times_ns[0] == 10 * NS
        and timeline.times_ns[-1] == 10 * NS + ((timeline.num_frames - 1) * NS) // 30
    )
    assert np.array_equal(timeline.held[Read("camera")], np.arange(timeline.num_frames))


def test_without_a_camera_the_grid_starts_when_every_stream_has_started():
    pose = 10 * NS + 3 * MS + np.arange(400) * 10 * MS
    command = 10 * NS + 7 * MS + np.arange(400) * 10 * MS
    timeline = build_timeline(
        BAG,
        {"pose": pose, "command": command},
        TOPICS,
        [Read("pose"), Read("command", 1)],
        None,
        25,
        100 * MS,
    )
    assert timeline.times_ns[0] == pose[0] and timeline.reference_counts == {}
