"""One camera of one bag episode as a `FrameSource`: the worker that encodes it reads the bag itself.

The recipe is small and picklable (the bag, the topic, which message is on screen at each frame); the
worker process opens the bag, reads that topic's messages in the bag's order, decodes only those shown,
and yields each as often as the timeline shows it.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import av
import numpy as np

from lerobot_dvrk.core.schema import VIDEO_HEIGHT, VIDEO_WIDTH
from lerobot_dvrk_conversion.bags.bag_reader import TypeSettings, connections_of, open_bag
from lerobot_dvrk_conversion.bags.errors import BagError, describe_error
from lerobot_dvrk_conversion.bags.images import ImageDecoder, ImageProblem
from lerobot_dvrk_conversion.bags.message_kinds import kind_of
from lerobot_dvrk_conversion.episode_source import FrameSource


@dataclass(frozen=True, eq=False)
class BagCameraFrames(FrameSource):
    """The frames of `topic` in `bag` at the episode's frames: message `positions[k]` at frame k."""

    bag: Path
    topic: str
    positions: np.ndarray
    """(N,) non-decreasing: each frame's message, as its place among the topic's messages."""
    types: TypeSettings
    resize: bool = False
    """Scale frames of another size to the dataset's (else they were refused before encoding)."""

    @property
    def num_frames(self) -> int:
        return len(self.positions)

    def frames(self) -> Iterator[av.VideoFrame]:
        repeats = np.bincount(self.positions)
        decoder = ImageDecoder()
        shown = 0
        with open_bag(self.bag, self.types, [self.topic]) as reader:
            connections = connections_of(reader, self.topic)
            if not connections:
                raise BagError(self.bag, self.topic, "topic missing (the bag changed since it was checked?)")
            kind = kind_of(reader.typestore.fielddefs, connections[0].msgtype)
            messages = reader.messages(connections)
            for position, times in enumerate(repeats):
                try:
                    connection, _, raw = next(messages)
                    if not times:
                        continue
                    frame = self._sized(decoder.decode(reader.deserialize(raw, connection.msgtype), kind))
                except StopIteration:
                    break
                except ImageProblem as err:
                    raise BagError(self.bag, self.topic, f"message {position}: {err}") from err
                except Exception as err:  # a bag damaged past its index fails inside rosbags
                    raise BagError(
                        self.bag,
                        self.topic,
                        f"message {position} cannot be read ({describe_error(err, self.bag)})",
                    ) from err
                for _ in range(times):
                    yield frame
                shown += times
        if shown != self.num_frames:
            raise BagError(
                self.bag, self.topic, f"the bag ended after {shown} of the episode's {self.num_frames} frames"
            )

    def _sized(self, frame: av.VideoFrame) -> av.VideoFrame:
        if (frame.width, frame.height) == (VIDEO_WIDTH, VIDEO_HEIGHT):
            return frame
        if not self.resize:
            raise ImageProblem(
                f"frame is {frame.width}x{frame.height}, expected {VIDEO_WIDTH}x{VIDEO_HEIGHT}"
            )
        return frame.reformat(width=VIDEO_WIDTH, height=VIDEO_HEIGHT, interpolation="AREA")
