"""One bag, read and checked in full, as the dataset writer's `EpisodeSource`: no frame decoded yet.

Every mapped topic is read and checked (types, stamps, values, each image's size from its header),
the timeline is built, and every vector of the episode computed; what remains for the encoder is the
recipe of each camera's frames. So every problem a bag has, short of an image whose data does not
decode, is found before anything is encoded.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lerobot_dvrk import __version__
from lerobot_dvrk.core.schema import CAMERAS, SCHEMA_VERSION, VIDEO_HEIGHT, VIDEO_WIDTH
from lerobot_dvrk_conversion.bags.bag_reader import open_bag
from lerobot_dvrk_conversion.bags.discover import bag_files, bag_format, bag_name
from lerobot_dvrk_conversion.bags.errors import BagError
from lerobot_dvrk_conversion.bags.features import DatasetStreams
from lerobot_dvrk_conversion.bags.frames import BagCameraFrames
from lerobot_dvrk_conversion.bags.settings import BagSettings
from lerobot_dvrk_conversion.bags.streams import Series, read_streams
from lerobot_dvrk_conversion.bags.timeline import NS, Read, Timeline, build_timeline
from lerobot_dvrk_conversion.bags.topic_map import camera_stream
from lerobot_dvrk_conversion.bags.vectors import bag_vectors, timeline_reads
from lerobot_dvrk_conversion.episode_source import EpisodeSource


@dataclass(frozen=True)
class InspectedBag:
    """Everything the dataset needs of one bag, before any frame is decoded."""

    bag: Path
    name: str
    """The bag relative to the folder of bags."""
    vectors: dict[str, np.ndarray]
    camera_topics: dict[str, str]
    camera_positions: dict[str, np.ndarray]
    """Camera -> (N,) the message of its topic shown at each frame."""
    record: dict
    """What the conversion records of this bag: format, clocks, grid, dropped messages, reference frames."""

    @property
    def num_frames(self) -> int:
        return len(next(iter(self.vectors.values())))


def reference_camera(streams: DatasetStreams, settings: BagSettings) -> str | None:
    """The camera that anchors the grid: the one asked for, else the first recorded."""
    if settings.reference_camera is not None:
        return settings.reference_camera
    return streams.cameras[0] if streams.cameras else None


def inspect_bag(
    bag: Path, folder: Path, found: dict[str, str], streams: DatasetStreams, settings: BagSettings
) -> InspectedBag:
    """Read and check `bag`, whose streams are on the topics `found` (survey_bag), into its episode."""
    reads = timeline_reads(streams)
    wanted = sorted({read.stream for read in reads})
    topics = {stream: found[stream] for stream in wanted}
    with open_bag(bag, settings.types, list(topics.values())) as reader:
        series = read_streams(reader, bag, topics)
    for camera in streams.cameras:
        _check_frame_size(bag, series[camera_stream(camera)], settings.resize)
    reference = reference_camera(streams, settings)
    timeline = build_timeline(
        bag,
        {stream: s.stamps_ns for stream, s in series.items()},
        topics,
        reads,
        camera_stream(reference) if reference else None,
        settings.fps,
        settings.max_age_ns,
    )
    return InspectedBag(
        bag=bag,
        name=bag_name(bag, folder),
        vectors=bag_vectors(series, timeline, streams),
        camera_topics={c: topics[camera_stream(c)] for c in streams.cameras},
        camera_positions={
            c: series[camera_stream(c)].positions[timeline.held[Read(camera_stream(c))]]
            for c in streams.cameras
        },
        record=_record(bag, series, timeline, reference),
    )


def _check_frame_size(bag: Path, series: Series, resize: bool) -> None:
    width, height = series.frame_size
    if (width, height) != (VIDEO_WIDTH, VIDEO_HEIGHT) and not resize:
        raise BagError(
            bag,
            series.topic,
            f"frames are {width}x{height}, the dataset's are {VIDEO_WIDTH}x{VIDEO_HEIGHT}: pass --resize "
            "to scale them",
        )


def _record(bag: Path, series: dict[str, Series], timeline: Timeline, reference: str | None) -> dict:
    return {
        "format": bag_format(bag),
        "start_time_ns": int(timeline.times_ns[0]),
        "frames": timeline.num_frames,
        "grid_phase_offset_s": timeline.phase_offset_ns / NS,
        "grid_frames_before_start": timeline.frames_before,
        "reference_camera": reference,
        "reference_frames": timeline.reference_counts,
        "topics": {
            stream: {
                "topic": s.topic,
                "type": s.msgtype,
                "stamps": s.clock,
                "messages": len(s),
                "dropped_zero_stamp": s.dropped,
            }
            for stream, s in sorted(series.items())
        },
    }


def fingerprint(bag: Path, settings: BagSettings, streams: DatasetStreams) -> dict:
    """What an episode is made from: its files (sizes and times) and every setting that shapes it."""
    return {
        "version": __version__,
        "schema_version": SCHEMA_VERSION,
        "files": {p.name: [p.stat().st_size, p.stat().st_mtime_ns] for p in bag_files(bag)},
        "settings": settings.to_json(),
        "streams": streams.to_json(),
    }


def episode_source(inspected: InspectedBag, settings: BagSettings, streams: DatasetStreams) -> EpisodeSource:
    """The writer's view of an inspected bag."""
    record = inspected.record
    return EpisodeSource(
        name=f"bag {inspected.name}",
        vectors=inspected.vectors,
        cameras={
            camera: BagCameraFrames(
                inspected.bag,
                inspected.camera_topics[camera],
                inspected.camera_positions[camera],
                settings.types,
                settings.resize,
            )
            for camera in CAMERAS
            if camera in inspected.camera_topics
        },
        columns={
            "bag": inspected.name,
            "bag_format": record["format"],
            "bag_start_time_ns": record["start_time_ns"],
        },
        fingerprint=fingerprint(inspected.bag, settings, streams),
    )
