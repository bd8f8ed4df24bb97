"""One camera of one episode -> its own video file and its camera stats: the unit of parallel work.

A worker process runs `encode_camera` on a `FrameSource`: frames are streamed from the source into the
encoder (no temporary images), the frames LeRobot samples for stats are counted on the way, and the
file is renamed into place only once its frame count is checked, with a record beside it that says
what it was made from (so that an interrupted conversion resumes from the finished ones).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lerobot_dvrk.core.schema import VIDEO_HEIGHT, VIDEO_WIDTH
from lerobot_dvrk_conversion.episode_source import FrameSource
from lerobot_dvrk_conversion.image_stats import ImageStats
from lerobot_dvrk_conversion.stats import Stats, downsample, sample_indices
from lerobot_dvrk_conversion.video_io import VideoWriter, probe_video


@dataclass(frozen=True)
class CameraJob:
    """Encode `source` into `video` at `fps`; `record` is the finished job's record (stats, fingerprint)."""

    source: FrameSource
    video: Path
    vcodec: str
    fps: int
    fingerprint: dict

    @property
    def record(self) -> Path:
        return self.video.with_suffix(".json")

    def is_done(self) -> bool:
        """An earlier run finished this job from the same inputs and settings."""
        if not (self.video.is_file() and self.record.is_file()):
            return False
        try:
            return json.loads(self.record.read_text())["fingerprint"] == self.fingerprint
        except (ValueError, KeyError):
            return False

    def stats(self) -> Stats:
        """The finished job's camera stats."""
        saved = json.loads(self.record.read_text())["stats"]
        return {key: np.asarray(value) for key, value in saved.items()}


def encode_camera(job: CameraJob) -> None:
    """Run one job (in a worker): encode, check the frame count, then put video and record in place."""
    partial = job.video.with_name(job.video.name + ".partial.mp4")
    job.video.parent.mkdir(parents=True, exist_ok=True)
    try:
        stats = _encode(job.source, partial, job.vcodec, job.fps)
        written = probe_video(partial).frames
        if written != job.source.num_frames:
            raise RuntimeError(
                f"{job.video}: encoder wrote {written} frames, expected {job.source.num_frames}"
            )
        os.replace(partial, job.video)
    finally:
        partial.unlink(missing_ok=True)
    record = {"fingerprint": job.fingerprint, "stats": {k: np.asarray(v).tolist() for k, v in stats.items()}}
    job.record.write_text(json.dumps(record))


def _encode(source: FrameSource, out: Path, vcodec: str, fps: int) -> Stats:
    n = source.num_frames
    stats_at = set(sample_indices(n))
    stats = ImageStats()
    with VideoWriter(out, VIDEO_WIDTH, VIDEO_HEIGHT, fps, vcodec) as writer:
        for frame in source.frames():
            if writer.frames_written in stats_at:
                stats.add(downsample(frame.to_ndarray(format="rgb24").transpose(2, 0, 1)))
            writer.write_frame(frame)
    if writer.frames_written != n:
        raise RuntimeError(f"{out}: the source gave {writer.frames_written} frames, expected {n}")
    return stats.result(n)
