"""Which streams a folder of bags records, decided from the topics of every bag before any is read.

One dataset has one feature set, so its bags must record the same streams. A stream the user named
(`TopicMap.explicit`) and arm 2's measured pose and setpoint are required in every bag. Any other stream
of the topic map is in the dataset when any bag records it, and then every bag must: a bag that lacks
it is bad (`--skip-bad` converts the others; removing the stream from the map, with an empty topic,
converts all without it). Arm 1 is in the dataset when any bag records one of its streams.
"""

from __future__ import annotations

from pathlib import Path

from lerobot_dvrk.core.schema import CAMERAS
from lerobot_dvrk_conversion.bags.bag_reader import TypeSettings, bag_topics, open_bag
from lerobot_dvrk_conversion.bags.errors import BagError
from lerobot_dvrk_conversion.bags.features import DatasetStreams
from lerobot_dvrk_conversion.bags.topic_map import COMPRESSED_SUFFIX, TopicMap, arm_stream, camera_stream


def survey_bag(bag: Path, topics: TopicMap, types: TypeSettings) -> dict[str, str]:
    """Stream -> the topic the bag records it on (a camera's raw topic, else its /compressed one)."""
    with open_bag(bag, types) as reader:
        recorded = bag_topics(reader)
    found = {}
    for stream, topic in topics.topics.items():
        if topic in recorded:
            found[stream] = topic
        elif stream.startswith("camera.") and topic + COMPRESSED_SUFFIX in recorded:
            found[stream] = topic + COMPRESSED_SUFFIX
    return found


def decide_streams(
    surveys: dict[Path, dict[str, str]], topics: TopicMap
) -> tuple[DatasetStreams, dict[Path, BagError]]:
    """The dataset's streams, and the bags that lack one of them."""

    def anywhere(stream: str) -> bool:
        return topics.required(stream) or any(stream in found for found in surveys.values())

    arm1 = any(
        anywhere(arm_stream("arm1", q)) for q in ("measured_cp", "setpoint_cp", "servo_cp", "measured_js")
    )
    arms = ("arm2", "arm1") if arm1 else ("arm2",)
    streams = DatasetStreams(
        cameras=tuple(c for c in CAMERAS if anywhere(camera_stream(c))),
        arm1=arm1,
        servo={arm: anywhere(arm_stream(arm, "servo_cp")) for arm in arms},
        joints={arm: anywhere(arm_stream(arm, "measured_js")) for arm in arms},
    )
    needed = [camera_stream(c) for c in streams.cameras]
    for arm in arms:
        needed += [arm_stream(arm, "measured_cp"), arm_stream(arm, "setpoint_cp")]
        needed += [arm_stream(arm, "servo_cp")] if streams.servo[arm] else []
        needed += [arm_stream(arm, "measured_js")] if streams.joints[arm] else []
    bad = {}
    for bag, found in surveys.items():
        missing = [s for s in needed if s not in found]
        if missing:
            bad[bag] = _missing_error(bag, missing, surveys, topics)
    return streams, bad


def _missing_error(
    bag: Path, missing: list[str], surveys: dict[Path, dict[str, str]], topics: TopicMap
) -> BagError:
    def why(stream: str) -> str:
        if topics.required(stream):
            return "named by the topic map"
        return f"recorded by {sum(stream in found for found in surveys.values())} other bag(s)"

    if len(missing) == 1:
        stream = missing[0]
        return BagError(bag, topics.topics[stream], f"mapped topic missing ({stream}, {why(stream)})")
    listed = "; ".join(f"{topics.topics[s]} ({s}, {why(s)})" for s in missing)
    return BagError(bag, None, f"mapped topics missing: {listed}")
