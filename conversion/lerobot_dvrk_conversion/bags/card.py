"""The dataset card (README.md) of a bag dataset, rendered from its info.json and meta/bags.json and the
schema's description of every feature (unit, meaning), so that it cannot drift from the data."""

from __future__ import annotations

import json
from pathlib import Path

from lerobot_dvrk.core.lerobot_compat import formats
from lerobot_dvrk.core.schema import TASK, VIDEO_HEIGHT, VIDEO_WIDTH, vector_features
from lerobot_dvrk_conversion.bags.features import DatasetStreams, card_notes, feature_sources

CARD = "README.md"


def streams_of(record: dict) -> DatasetStreams:
    s = record["streams"]
    return DatasetStreams(tuple(s["cameras"]), s["arm1"], s["servo_cp"], s["measured_js"])


def render_bag_card(info: dict, record: dict, repo_id: str) -> str:
    streams = streams_of(record)
    sources = feature_sources(streams)
    settings = record["settings"]
    topics = settings["topic_map"]["topics"]
    features = info["features"]
    rows = "\n".join(
        f"| `{f.key}` | {len(f.names)} | {sources[f.key]} | {f.unit} | {f.meaning} |"
        for f in vector_features()
        if f.key in features
    )
    mapped = "\n".join(
        f"| {stream} | `{topics[stream]}` |" for stream in _used_streams(streams) if stream in topics
    )
    cameras = ", ".join(streams.cameras) or "none"
    notes = "\n".join(f"- {note}" for note in card_notes(streams))
    skipped = record["skipped_bags"]
    skipped_text = "".join(f"\n  - `{bag}`: {why}" for bag, why in skipped.items()) if skipped else " none"
    bags = "\n".join(
        f"  {e['episode_index']}. `{e['bag']}` ({e['format']}, {e['frames']} frames)"
        for e in record["episodes"]
    )
    return f"""---
tags:
- LeRobot
- dvrk
- surgical-robotics
- rosbag
configs:
- config_name: default
  data_files: data/*/*.parquet
---

# {repo_id}: dVRK recordings (ROS bags) with the features of the d-lfd dataset

Converted from a folder of ROS bags by {record["converter"]} (feature schema {record["schema_version"]},
LeRobot dataset format {info["codebase_version"]}), one episode per bag, with the features of the converted
d-lfd release so that the same policies train on both and, with both arms and all six cameras, the two merge.

- episodes: {info["total_episodes"]}, in the order of the bags' paths:
{bags}
- frames: {info["total_frames"]}, {info["fps"]} fps; cameras: {cameras}
- task: "{TASK}" (the d-lfd task string, kept so that the datasets merge)
- skipped bags:{skipped_text}

## Where each stream comes from
| stream | topic |
|---|---|
{mapped}

{notes}

## Time
Header stamps (a topic without a header, or whose stamps are all zero, uses the bag's receive time:
`meta/bags.json` says which each topic used; CRTK's zero stamp marks invalid data, and such messages
are left out). Frame k is at a fixed {info["fps"]} fps grid time t_k, anchored on the reference camera
so that each of its frames is on screen for one frame; every stream holds its last sample stamped at
or before t_k, never a later one; a command for t+1 (`action`, `command.*`) is the one in force at
t_(k+1). A held sample older than {settings["max_age_s"]} s is a gap in the recording: such a bag is
refused. `meta/bags.json` records each episode's first frame time (`start_time_ns`, on the bag's clock).

## Features
Cameras `observation.images.<camera>`: video ({VIDEO_HEIGHT}, {VIDEO_WIDTH}, 3), re-encoded
({record["vcodec"]}). Vectors, float32 (`source.trial` int64):

| key | dim | from | unit | content |
|---|---|---|---|---|
{rows}

Poses are [x, y, z] in metres then a unit quaternion [qx, qy, qz, qw] (scalar last): qw >= 0 at an
episode's first frame, then each takes the sign nearer its predecessor; setpoints and commands the sign
nearer the measured pose's at the same frame. The `*pose_matrix` features are computed from the poses.

## Loading
```python
from lerobot.datasets.lerobot_dataset import LeRobotDataset
ds = LeRobotDataset("{repo_id}")  # or root=<local folder>
```
"""


def _used_streams(streams: DatasetStreams) -> list[str]:
    used = [f"camera.{c}" for c in streams.cameras]
    for arm in streams.arms:
        used += [f"{arm}.measured_cp", f"{arm}.setpoint_cp"]
        used += [f"{arm}.servo_cp"] if streams.servo[arm] else []
        used += [f"{arm}.measured_js"] if streams.joints[arm] else []
    return used


def write_bag_card(root: Path, repo_id: str, record: dict) -> None:
    info = json.loads((Path(root) / formats.INFO_PATH).read_text())
    (Path(root) / CARD).write_text(render_bag_card(info, record, repo_id))
