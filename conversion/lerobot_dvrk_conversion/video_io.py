"""Decode source mp4s and encode dataset videos with PyAV, frame-exact, without temporary images.

Encoding uses LeRobot's own codec options (lerobot_compat.formats.encoder_options), so the output
matches what `LeRobotDataset.save_episode` would write, minus its PNG round trip. A camera's episodes are
encoded one file each, then joined into the dataset's video files by `concatenate` (packets copied, not
re-encoded), as LeRobot's aggregation joins them. The converter hands
decoded frames to the encoder as they are (`iter_video_frames` -> `VideoWriter.write_frame`): the
sources are already yuv420p, so this skips a YUV -> RGB -> YUV round trip.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import av
import numpy as np

from lerobot_dvrk.core.lerobot_compat.formats import encoder_options
from lerobot_dvrk.core.thread_scheduling import keep_thread_scheduling
from lerobot_dvrk_conversion.errors import RawDataError


@dataclass(frozen=True)
class VideoProbe:
    """What a video's container says without decoding a frame."""

    frames: int
    width: int
    height: int
    codec: str
    """The stream's codec as the container names it (e.g. 'av1', 'h264')."""


def probe_video(path: Path, trial: int | None = None) -> VideoProbe:
    """Frame count (one video packet per frame for these streams) and frame size, without decoding."""
    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            width, height = stream.codec_context.width, stream.codec_context.height
            codec = stream.codec.canonical_name
            frames = sum(1 for packet in container.demux(stream) if packet.size > 0)
    except (av.error.FFmpegError, IndexError) as err:
        raise RawDataError(trial, path, f"not a readable video ({err})") from err
    return VideoProbe(frames, width, height, codec)


def count_frames(path: Path, trial: int | None = None) -> int:
    """Number of video packets (= frames for these intra/inter-coded streams), without decoding."""
    return probe_video(path, trial).frames


def iter_video_frames(path: Path, trial: int | None = None, threads: int = 1) -> Iterator[av.VideoFrame]:
    """Every decoded frame of the first video stream, in presentation order."""
    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            stream.thread_count = threads
            yield from container.decode(stream)
    except (av.error.FFmpegError, IndexError) as err:
        raise RawDataError(trial, path, f"video cannot be decoded ({err})") from err


def iter_indexed_frames(
    path: Path, first: int, trial: int | None = None
) -> Iterator[tuple[int, av.VideoFrame]]:
    """(frame index, frame) of every frame from `first` to the end, decoded from the last keyframe at or
    before it: the frames before that keyframe are never decoded (a d-lfd video starts seconds before the
    robot log, and decoding is the part of a conversion that is not encoding). Indices come from the
    presentation times; they must follow each other, one frame a step."""
    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            stream.thread_count = 1
            start = stream.start_time or 0
            seconds_per_frame = 1 / float(stream.average_rate)
            if first > 0:
                container.seek(start + int(first * seconds_per_frame / stream.time_base), stream=stream)
            expected = None
            for frame in container.decode(stream):
                index = round(float((frame.pts - start) * frame.time_base) / seconds_per_frame)
                if expected is None and index > first:  # the seek overshot: decode from the start
                    yield from _indexed_from_start(path, trial)
                    return
                if expected is not None and index != expected:
                    raise RawDataError(trial, path, f"frame {expected} is missing (the next is {index})")
                expected = index + 1
                yield index, frame
    except (av.error.FFmpegError, IndexError) as err:
        raise RawDataError(trial, path, f"video cannot be decoded ({err})") from err


def _indexed_from_start(path: Path, trial: int | None) -> Iterator[tuple[int, av.VideoFrame]]:
    yield from enumerate(iter_video_frames(path, trial))


def iter_frames(path: Path, trial: int | None = None, threads: int = 1) -> Iterator[np.ndarray]:
    """Every frame of the first video stream as (H, W, 3) uint8 RGB, in presentation order."""
    for frame in iter_video_frames(path, trial, threads):
        yield frame.to_ndarray(format="rgb24")


class VideoWriter:
    """Encodes RGB frames into an mp4 at `fps` with LeRobot's settings for `vcodec`."""

    def __init__(self, path: Path, width: int, height: int, fps: int, vcodec: str, threads: int = 1):
        options = encoder_options(vcodec, threads)
        av.logging.set_level(av.logging.ERROR)  # x264 prints per-file statistics at INFO
        os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1 prints its configuration banner unless told not to
        self.path = path
        self.frames_written = 0
        self._time_base = Fraction(1, fps)
        self._container = av.open(str(path), "w")
        self._stream = self._container.add_stream(vcodec, fps, options=options)
        self._stream.pix_fmt = "yuv420p"
        self._stream.width = width
        self._stream.height = height

    def write(self, rgb: np.ndarray) -> None:
        self.write_frame(av.VideoFrame.from_ndarray(rgb, format="rgb24"))

    def write_frame(self, frame: av.VideoFrame) -> None:
        """Encode `frame` as the next frame; it may be written again (a repeated frame) afterwards.

        PyAV converts it to the stream's pixel format only if it differs. A decoded frame carries its
        source's time base, which PyAV would rescale our frame-count pts from, and its source picture
        type, which libx264 and libsvtav1 obey as a forced frame type: both are reset, so timestamps and
        group-of-pictures size are LeRobot's, not the source's.
        """
        frame.pict_type = av.video.frame.PictureType.NONE
        frame.time_base = self._time_base
        frame.pts = self.frames_written
        with keep_thread_scheduling():  # the encoder opens at the first frame (thread_scheduling)
            packets = self._stream.encode(frame)
        for packet in packets:
            self._container.mux(packet)
        self.frames_written += 1

    def close(self) -> None:
        with keep_thread_scheduling():
            packets = self._stream.encode()
        for packet in packets:
            self._container.mux(packet)
        self._container.close()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self._container.close()


def concatenate(inputs: list[Path], output: Path) -> None:
    """Join videos of the same stream settings into `output`, each after the last, by copying packets
    (LeRobot's `concatenate_video_files` does the same); the index is written at the front of the file
    (faststart), as LeRobot's own files have it, so a player can start before the end has arrived."""
    av.logging.set_level(av.logging.ERROR)  # the faststart pass announces itself at INFO
    with av.open(str(output), "w", options={"movflags": "faststart"}) as out:
        stream = None
        offset = 0
        for path in inputs:
            with av.open(str(path)) as source:
                source_stream = source.streams.video[0]
                if stream is None:
                    stream = out.add_stream_from_template(source_stream, opaque=True)
                    # the inputs' time base, as LeRobot's files keep it: the muxer's own (1/90000)
                    # would break LeRobot's concatenation of our files with its recordings'
                    stream.time_base = source_stream.time_base
                end = offset
                for packet in source.demux(source_stream):
                    if packet.dts is None:  # the demuxer's end-of-stream packet
                        continue
                    end = max(end, offset + packet.pts + packet.duration)
                    packet.pts += offset
                    packet.dts += offset
                    packet.stream = stream
                    out.mux(packet)
                offset = end
