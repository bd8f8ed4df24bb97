"""The settings of a bag conversion: topics, types, the frame grid, the staleness limit, frame sizes."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot_dvrk.core.schema import FPS
from lerobot_dvrk_conversion.bags.bag_reader import TypeSettings
from lerobot_dvrk_conversion.bags.topic_map import TopicMap, build_topic_map

DEFAULT_MAX_AGE_S = 0.1
"""A stream published at the grid's rate or faster (dVRK state topics: 100 Hz; cameras: 25-30 Hz) never
holds a sample older than one of its periods plus its jitter; 0.1 s leaves room for a loaded recorder
and still catches a lost stretch of data."""


@dataclass(frozen=True)
class BagSettings:
    topics: TopicMap = field(default_factory=build_topic_map)
    types: TypeSettings = field(default_factory=TypeSettings)
    fps: int = FPS
    """The dataset's frame rate: the grid's (the release's 25 fps keeps the two mergeable)."""
    max_age_s: float = DEFAULT_MAX_AGE_S
    """A held sample older than this at a frame's time is a gap in the recording (an error)."""
    reference_camera: str | None = None
    """The camera whose frames anchor the grid (default: the first camera of schema.CAMERAS recorded)."""
    resize: bool = False
    """Scale frames of another size to the dataset's 310x244 (else such a camera is an error)."""

    @property
    def max_age_ns(self) -> int:
        return round(self.max_age_s * 1e9)

    def to_json(self) -> dict:
        return {
            "topic_map": self.topics.to_json(),
            "types": self.types.to_json(),
            "fps": self.fps,
            "max_age_s": self.max_age_s,
            "reference_camera": self.reference_camera,
            "resize": self.resize,
        }
