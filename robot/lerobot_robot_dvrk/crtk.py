"""CRTK topic names of a dVRK 2.x arm, and the camera topics the robot reads by default.

A dVRK 2.x names its topics `/<arm>/<command>` (`/PSM2/measured_cp`; no `dvrk/` prefix since 2.0). A lab
that remaps them under a namespace sets `namespace` (e.g. `/dvrk`).
"""

from __future__ import annotations

from lerobot_dvrk.core.schema import CAMERAS

POSE_MESSAGES = ("PoseStamped", "TransformStamped")
"""`measured_cp` / `setpoint_cp` come as PoseStamped from dVRK 2.2 on, as TransformStamped in 2.0-2.1."""

IMAGE_TRANSPORTS = ("raw", "compressed")


def arm_topic(namespace: str, arm: str, command: str) -> str:
    """`/PSM2/measured_cp` for arm `PSM2` and command `measured_cp`, under `namespace` if any."""
    prefix = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return f"{prefix}/{arm.strip('/')}/{command}"


def default_image_topics() -> dict[str, str]:
    """One raw image topic per camera of the dataset: `/p1/left/image_raw` for `p1_left`, ..."""
    topics = {}
    for camera in CAMERAS:
        pair, side = camera.split("_")
        topics[camera] = f"/{pair}/{side}/image_raw"
    return topics


def image_topic(topic: str, transport: str) -> str:
    """The topic a camera's frames come on: `<topic>/compressed` for the compressed transport."""
    if transport not in IMAGE_TRANSPORTS:
        raise ValueError(f"unknown image transport {transport!r}: use one of {', '.join(IMAGE_TRANSPORTS)}")
    return topic.rstrip("/") + ("/compressed" if transport == "compressed" else "")
