"""Which bag topic feeds which stream of the dataset: CRTK names by default, a dVRK 1.x preset, overrides.

A stream is one recorded quantity the converter reads: per arm (`arm2` = the controlled PSM of the
dataset, `arm1` = the other) its measured pose, setpoint, servo command and joints, and per camera
(schema.CAMERAS) its images. Topics come from a preset (`dvrk2`: the CRTK names dVRK 2.x publishes
under each arm's namespace; `dvrk1`: the names of dVRK 1.x), then a mapping file, then flags. Streams
the user names (in the file or by a flag) are required in every bag; those only the preset names are
used where the bags have them.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from lerobot_dvrk.core.schema import ARMS, CAMERAS, STEREO_PAIRS

POSE_QUANTITIES = ("measured_cp", "setpoint_cp", "servo_cp")
ARM_QUANTITIES = (*POSE_QUANTITIES, "measured_js")

ARM_STREAMS: tuple[str, ...] = tuple(f"{arm}.{q}" for arm in ("arm2", "arm1") for q in ARM_QUANTITIES)
CAMERA_STREAMS: tuple[str, ...] = tuple(f"camera.{c}" for c in CAMERAS)
STREAMS: tuple[str, ...] = (*ARM_STREAMS, *CAMERA_STREAMS)

ALWAYS_REQUIRED = ("arm2.measured_cp", "arm2.setpoint_cp")
"""Without arm 2's measured pose and setpoint there is no `observation.state` nor setpoint."""

DEFAULT_NAMESPACES = {"arm1": "/PSM1", "arm2": "/PSM2"}
"""arm 2 is the arm that `action` commands (the d-lfd tissue grasper), arm 1 the other PSM."""

PRESETS: dict[str, dict[str, str]] = {
    # dVRK 2.x: CRTK names under the arm's namespace (crtk.md; setpoint_cp is what the arm servoes to).
    "dvrk2": {
        "measured_cp": "measured_cp",
        "setpoint_cp": "setpoint_cp",
        "servo_cp": "servo_cp",
        "measured_js": "measured_js",
    },
    # dVRK 1.x (before CRTK): current / desired pose, the Cartesian position command, joint state.
    "dvrk1": {
        "measured_cp": "position_cartesian_current",
        "setpoint_cp": "position_cartesian_desired",
        "servo_cp": "set_position_cartesian",
        "measured_js": "state_joint_current",
    },
}

DEFAULT_CAMERA_TOPICS = {
    f"{pair}_{side}": f"/{pair}/{side}/image_raw" for pair in STEREO_PAIRS for side in ("left", "right")
}
"""A stereo pair publishes `/<rig>/left/image_raw` and `/<rig>/right/image_raw` (the dVRK video
pipeline's layout); the d-lfd pair names stand for the rig names."""

PRESET_CAMERA_TOPICS: dict[str, dict[str, str]] = {
    "dvrk2": {},
    # The dVRK 1.x stereo endoscope through the decklink driver, as in the public CUHK-JHU bags.
    "dvrk1": {
        "p1_left": "/jhu_daVinci/left/decklink/camera/image_raw",
        "p1_right": "/jhu_daVinci/right/decklink/camera/image_raw",
    },
}

COMPRESSED_SUFFIX = "/compressed"
"""image_transport publishes a camera's JPEG or PNG images at `<topic>/compressed`: a camera whose raw
topic is absent from a bag is read from there."""


class TopicMapError(ValueError):
    """A mapping file or flag that names an unknown stream, camera or preset."""


@dataclass(frozen=True)
class TopicMap:
    """Stream -> topic for every stream to look for, and which of them the user named."""

    topics: dict[str, str]
    explicit: frozenset[str] = field(default_factory=frozenset)
    preset: str = "dvrk2"

    def required(self, stream: str) -> bool:
        """A stream that every bag must hold (an absent one makes the bag bad)."""
        return stream in ALWAYS_REQUIRED or stream in self.explicit

    def to_json(self) -> dict:
        return {"preset": self.preset, "topics": dict(self.topics), "named": sorted(self.explicit)}


def camera_stream(camera: str) -> str:
    return f"camera.{camera}"


def arm_stream(arm: str, quantity: str) -> str:
    return f"{arm}.{quantity}"


def build_topic_map(
    preset: str | None = None,
    namespaces: dict[str, str] | None = None,
    mapping_file: Path | None = None,
    overrides: dict[str, str] | None = None,
) -> TopicMap:
    """The topic map of a preset (`preset`, else the mapping file's, else dvrk2), with the mapping file's
    namespaces and topics, then the flags' (`namespaces`, `overrides`), applied over it. A topic of ""
    removes a stream (it is then not converted)."""
    file = _read_mapping_file(mapping_file) if mapping_file else {}
    preset = preset or file.pop("preset", "dvrk2")
    if preset not in PRESETS:
        raise TopicMapError(f"unknown preset {preset!r}: use {' or '.join(PRESETS)}")
    names = {**DEFAULT_NAMESPACES, **file.pop("namespaces", {}), **(namespaces or {})}
    topics: dict[str, str] = {}
    for arm in ARMS:
        namespace = "/" + names[arm].strip("/")
        for quantity, name in PRESETS[preset].items():
            topics[arm_stream(arm, quantity)] = f"{namespace}/{name}"
    for camera, topic in {**DEFAULT_CAMERA_TOPICS, **PRESET_CAMERA_TOPICS[preset]}.items():
        topics[camera_stream(camera)] = topic
    named = {**file.pop("topics", {}), **(overrides or {})}
    for stream, topic in named.items():
        check_stream(stream)
        topics[stream] = topic
    return TopicMap(
        topics={s: t for s, t in topics.items() if t},
        explicit=frozenset(s for s, t in named.items() if t),
        preset=preset,
    )


def check_stream(stream: str) -> None:
    if stream not in STREAMS:
        raise TopicMapError(
            f"unknown stream {stream!r}: use arm1|arm2.{'|'.join(ARM_QUANTITIES)} or camera.<camera> "
            f"({', '.join(CAMERAS)})"
        )


def _read_mapping_file(path: Path) -> dict:
    """A TOML file: `preset = "dvrk1"`, `[namespaces] arm2 = "/PSM3"`, `[topics] "arm2.servo_cp" = ...`,
    `[cameras] p1_left = "/ecm/left/image_raw"` (an empty topic removes a stream)."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise TopicMapError(f"{path}: not a readable TOML mapping file ({err})") from err
    unknown = sorted(set(data) - {"preset", "namespaces", "topics", "cameras"})
    if unknown:
        raise TopicMapError(f"{path}: unknown key(s) {unknown}: use preset, namespaces, topics, cameras")
    out: dict = {}
    if "preset" in data:
        out["preset"] = str(data["preset"])
    namespaces = _table(data, "namespaces", path)
    bad = sorted(set(namespaces) - set(ARMS))
    if bad:
        raise TopicMapError(f"{path}: [namespaces] {bad}: only {', '.join(ARMS)} have a namespace")
    out["namespaces"] = namespaces
    topics = _table(data, "topics", path)
    cameras = _table(data, "cameras", path)
    bad = sorted(set(cameras) - set(CAMERAS))
    if bad:
        raise TopicMapError(f"{path}: [cameras] {bad}: cameras are {', '.join(CAMERAS)}")
    out["topics"] = {**topics, **{camera_stream(c): t for c, t in cameras.items()}}
    for stream in out["topics"]:
        try:
            check_stream(stream)
        except TopicMapError as err:
            raise TopicMapError(f"{path}: {err}") from None
    return out


def _table(data: dict, name: str, path: Path) -> dict[str, str]:
    table = data.get(name, {})
    if not isinstance(table, dict) or not all(isinstance(v, str) for v in table.values()):
        raise TopicMapError(f"{path}: [{name}] must map names to topic strings")
    return dict(table)
