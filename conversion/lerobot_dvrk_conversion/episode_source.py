"""What the dataset writer needs of one episode, whatever recorded it: a d-lfd trial, a lab's ROS bag.

An `EpisodeSource` is fully synced before anything is encoded: every vector feature as an (N, dim)
array, and per camera a `FrameSource` that yields exactly the N frames of the dataset's frame grid. Both
are plain picklable values, so the writer can hand each camera of each episode to a worker process,
which opens the source there and streams its frames into the encoder.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass, field

import av
import numpy as np


class FrameSource(ABC):
    """One camera's frames of one episode: a recipe that a worker process runs."""

    @property
    @abstractmethod
    def num_frames(self) -> int:
        """How many frames `frames()` yields: the episode's length."""

    @abstractmethod
    def frames(self) -> Iterator[av.VideoFrame]:
        """The episode's frames in order, each of the dataset's frame size, in any pixel format PyAV
        converts (a frame shown for two samples may be the same object twice). Bad input raises an
        `InputError` naming its file."""


@dataclass(frozen=True)
class EpisodeVideos:
    """What encoding needs of an episode: known once its inputs are checked, before its vectors."""

    name: str
    cameras: dict[str, FrameSource]
    fingerprint: dict = field(default_factory=dict)


@dataclass(frozen=True)
class EpisodeSource:
    """One synced episode, ready to encode."""

    name: str
    """How progress and errors name it: "trial 3", "bag 2024-05-01-run1.mcap"."""
    vectors: dict[str, np.ndarray]
    """Every vector feature of the dataset -> (N, dim) array of the feature's dtype."""
    cameras: dict[str, FrameSource]
    """Camera name (schema.CAMERAS) -> its N frames."""
    columns: dict[str, int | float | str] = field(default_factory=dict)
    """Further per-episode columns of meta/episodes (e.g. the trial, its split, where it came from)."""
    fingerprint: dict = field(default_factory=dict)
    """What the episode is made from (file sizes and times, settings): `--resume` reuses an episode
    encoded by an earlier run only if its fingerprint is equal."""

    @property
    def num_frames(self) -> int:
        return len(next(iter(self.vectors.values())))

    @property
    def videos(self) -> EpisodeVideos:
        return EpisodeVideos(self.name, self.cameras, self.fingerprint)
