"""Decoding and encoding frame-exact, and joining videos, as the converter does it."""

from __future__ import annotations

import os
import threading
from fractions import Fraction

import av
import numpy as np
import pytest

from lerobot_dvrk.core.lerobot_compat.formats import VCODECS
from lerobot_dvrk.core.schema import FPS
from lerobot_dvrk.core.thread_scheduling import (
    current_scheduling,
    keep_thread_scheduling,
    make_every_thread_ordinary,
)
from lerobot_dvrk_conversion.video_io import (
    VideoWriter,
    concatenate,
    iter_frames,
    iter_indexed_frames,
    iter_video_frames,
    probe_video,
)


def _source_video(path, frames: int, gop: int) -> None:
    """An h264 source whose group of pictures (and time base) differ from what VideoWriter writes."""
    rng = np.random.default_rng(3)
    with av.open(str(path), "w") as container:
        stream = container.add_stream("h264", 25, options={"g": str(gop), "crf": "18"})
        stream.width, stream.height, stream.pix_fmt = 64, 48, "yuv420p"
        for i in range(frames):
            rgb = np.full((48, 64, 3), 40 + 8 * i, dtype=np.uint8)
            rgb[10:20, 5 + i : 15 + i] = rng.integers(0, 255, 3, dtype=np.uint8)
            frame = av.VideoFrame.from_ndarray(rgb, format="rgb24")
            frame.pts = i
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)


def _keyframes_and_times(path) -> tuple[list[int], list[Fraction]]:
    with av.open(str(path)) as container:
        keys = [p.is_keyframe for p in container.demux(video=0) if p.size]
    with av.open(str(path)) as container:
        times = [f.pts * f.time_base for f in container.decode(video=0)]
    return np.flatnonzero(keys).tolist(), times


def test_decoded_frames_reencode_like_fresh_rgb_frames(tmp_path):
    """Decoded frames carry the source's time base and picture types; neither reaches the output."""
    source = tmp_path / "source.mp4"
    _source_video(source, frames=12, gop=12)
    picks = [0, 1, 2, 3, 3, 4, 5, 6, 7, 8, 9, 10, 11]  # frame 3 shown twice, as the sync rule does
    decoded, rgb = list(iter_video_frames(source)), list(iter_frames(source))
    with VideoWriter(tmp_path / "direct.mp4", 64, 48, 25, "h264") as writer:
        for i in picks:
            writer.write_frame(decoded[i])
    with VideoWriter(tmp_path / "via_rgb.mp4", 64, 48, 25, "h264") as writer:
        for i in picks:
            writer.write(rgb[i])
    keys, times = _keyframes_and_times(tmp_path / "direct.mp4")
    assert times == [Fraction(i, 25) for i in range(len(picks))]
    assert (keys, times) == _keyframes_and_times(tmp_path / "via_rgb.mp4")
    assert keys[:2] == [0, 2]  # LeRobot's g=2, not the source's single keyframe
    for got, i in zip(iter_frames(tmp_path / "direct.mp4"), picks, strict=True):
        mse = np.mean((got.astype(float) - rgb[i].astype(float)) ** 2)
        assert 10 * np.log10(255**2 / max(mse, 1e-9)) > 30


@pytest.mark.parametrize("vcodec", VCODECS)
def test_concatenated_videos_keep_every_packet_and_continue_the_clock(tmp_path, vcodec):
    parts = []
    for i, n in enumerate((5, 7)):
        path = tmp_path / f"part{i}.mp4"
        with VideoWriter(path, 32, 24, FPS, vcodec) as writer:
            for k in range(n):
                writer.write(np.full((24, 32, 3), 20 * k + 100 * i, dtype=np.uint8))
        parts.append(path)
    joined = tmp_path / "joined.mp4"
    concatenate(parts, joined)
    with av.open(str(joined)) as container, av.open(str(parts[0])) as part:
        times = [float(f.pts * f.time_base) for f in container.decode(video=0)]
        # the parts' time base, as in LeRobot's files: LeRobot concatenates ours with its own only then
        assert container.streams.video[0].time_base == part.streams.video[0].time_base == Fraction(1, 12800)
    assert times == pytest.approx([k / FPS for k in range(12)])
    assert probe_video(joined).frames == 12
    frames = list(iter_frames(joined))
    assert abs(int(frames[5].mean()) - 100) <= 2 and abs(int(frames[4].mean()) - 80) <= 2


def _gop_video(path, frames: int, gop: int) -> list[np.ndarray]:
    """An h264 video with a keyframe every `gop` frames, each frame its own shade; returns the frames."""
    with av.open(str(path), "w") as container:
        stream = container.add_stream(
            "h264", FPS, options={"g": str(gop), "keyint_min": str(gop), "crf": "18"}
        )
        stream.width, stream.height, stream.pix_fmt = 32, 24, "yuv420p"
        for i in range(frames):
            frame = av.VideoFrame.from_ndarray(np.full((24, 32, 3), 5 * i, dtype=np.uint8), format="rgb24")
            frame.pts = i
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return list(iter_frames(path))


@pytest.mark.parametrize("first", [0, 1, 9, 10, 11, 33])
def test_decoding_from_a_frame_starts_at_its_keyframe_and_gives_the_full_decodes_frames(tmp_path, first):
    full = _gop_video(tmp_path / "gop.mp4", frames=40, gop=10)
    with av.open(str(tmp_path / "gop.mp4")) as container:
        packets = sorted((p.pts, p.is_keyframe) for p in container.demux(video=0) if p.pts is not None)
    keyframes = [i for i, (_, key) in enumerate(packets) if key]
    assert len(keyframes) >= 4
    decoded = [(i, f.to_ndarray(format="rgb24")) for i, f in iter_indexed_frames(tmp_path / "gop.mp4", first)]
    assert decoded[0][0] == max(k for k in keyframes if k <= first)  # its keyframe, not frame 0
    assert [i for i, _ in decoded] == list(range(decoded[0][0], 40))
    for i, rgb in decoded:
        np.testing.assert_array_equal(rgb, full[i])


@pytest.mark.real_data
def test_a_real_trial_decodes_from_its_first_samples_keyframe_as_in_full(real_raw):
    path = real_raw / "1" / "p1_left.mp4"
    full = list(iter_frames(path))
    decoded = list(iter_indexed_frames(path, 92))  # trial 1's first sample shows frame 92
    assert 0 < decoded[0][0] <= 92 and decoded[-1][0] == len(full) - 1
    for i, frame in decoded[:: len(decoded) // 7]:
        np.testing.assert_array_equal(frame.to_ndarray(format="rgb24"), full[i])


def _in_a_thread(work) -> None:
    """Run `work` in a new thread (whose scheduling a test may change without touching the suite's)."""
    errors: list[BaseException] = []

    def run() -> None:
        try:
            work()
        except BaseException as err:  # noqa: BLE001 - re-raised in the test's thread
            errors.append(err)

    thread = threading.Thread(target=run)
    thread.start()
    thread.join()
    if errors:
        raise errors[0]


@pytest.mark.parametrize("vcodec", VCODECS)
def test_encoding_leaves_the_threads_scheduling_as_it_was(vcodec, tmp_path):
    """SVT-AV1 makes the encoding thread real-time when it may (as root): the writer gives it back."""

    def encode() -> None:
        before = current_scheduling()
        with VideoWriter(tmp_path / "v.mp4", 64, 48, FPS, vcodec) as writer:
            writer.write(np.zeros((48, 64, 3), dtype=np.uint8))
            assert current_scheduling() == before
        assert current_scheduling() == before

    _in_a_thread(encode)


def test_a_thread_made_real_time_inside_the_block_is_given_its_scheduling_back():
    if os.geteuid() != 0:
        pytest.skip("only root may make a thread real-time")

    def work() -> None:
        before = current_scheduling()
        with keep_thread_scheduling():
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
            assert current_scheduling() == (os.SCHED_FIFO, 1)
        assert current_scheduling() == before

    _in_a_thread(work)


def test_every_real_time_thread_of_the_process_is_made_ordinary():
    if os.geteuid() != 0:
        pytest.skip("only root may make a thread real-time")
    made_real_time, checked = threading.Event(), threading.Event()
    seen: list[tuple[int, int] | None] = []

    def real_time_thread() -> None:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        made_real_time.set()
        checked.wait(timeout=60)
        seen.append(current_scheduling())

    thread = threading.Thread(target=real_time_thread)
    thread.start()
    made_real_time.wait(timeout=60)
    assert make_every_thread_ordinary() == 1
    checked.set()
    thread.join()
    assert seen == [(os.SCHED_OTHER, 0)]
