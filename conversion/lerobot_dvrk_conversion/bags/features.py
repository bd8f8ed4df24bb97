"""The features of a bag dataset: those of the converted release, less what the bags do not record.

A folder of bags with both arms and all six cameras gives exactly `schema.dataset_features()`, so it
merges with a conversion of the release; without arm 1 its features go, and each camera the bags lack
is left out. What the bags cannot have is still there, zero, so that the two merge: the release's
red-cross detections and calibration (`schema.RELEASE_ONLY`), and the joints where no joint state was
recorded. `source.trial` is `schema.NOT_A_TRIAL` on every frame.
"""

from __future__ import annotations

from dataclasses import dataclass

from lerobot_dvrk.core.schema import (
    ACTION,
    ARM1_POSE,
    ARM1_SETPOINT,
    CAMERAS,
    IMAGE_KEYS,
    NOT_A_TRIAL,
    RELEASE_ONLY,
    SETPOINT,
    SETPOINT_VALID,
    SOURCE_TRIAL,
    STATE,
    dataset_features,
    image_key,
)

ARM1_FEATURES: tuple[str, ...] = (
    ARM1_POSE,
    ARM1_SETPOINT,
    "observation.arm1.joints",
    "observation.arm1.pose_matrix",
    "command.arm1.pose",
    "command.arm1.pose_matrix",
)


@dataclass(frozen=True)
class DatasetStreams:
    """What every bag of a dataset records, decided from all of them before anything is encoded."""

    cameras: tuple[str, ...]
    """Cameras in schema.CAMERAS order."""
    arm1: bool
    servo: dict[str, bool]
    """Arm -> whether its servo_cp commands were recorded (else its next setpoint is its command)."""
    joints: dict[str, bool]
    """Arm -> whether its measured_js was recorded (else its joints are zero)."""

    @property
    def arms(self) -> tuple[str, ...]:
        return ("arm2", "arm1") if self.arm1 else ("arm2",)

    def to_json(self) -> dict:
        return {
            "cameras": list(self.cameras),
            "arm1": self.arm1,
            "servo_cp": self.servo,
            "measured_js": self.joints,
        }


def bag_features(streams: DatasetStreams) -> dict[str, dict]:
    """The LeRobot feature dict of a bag dataset (`schema.dataset_features` order, a subset of it)."""
    dropped = {image_key(c) for c in CAMERAS if c not in streams.cameras}
    if not streams.arm1:
        dropped.update(ARM1_FEATURES)
    return {key: ft for key, ft in dataset_features().items() if key not in dropped}


def missing_from_release(streams: DatasetStreams) -> list[str]:
    """The release's features a bag dataset lacks (it then merges only with bag datasets like it)."""
    return [key for key in dataset_features() if key not in bag_features(streams)]


def card_notes(streams: DatasetStreams) -> list[str]:
    """What a card says about how the bags' recording differs from the release's."""
    notes = []
    lacking = [c for c in CAMERAS if c not in streams.cameras]
    if lacking:
        keys = ", ".join(f"`{image_key(c)}`" for c in lacking)
        notes.append(
            f"The bags record {len(streams.cameras)} of the release's six cameras: {keys} are left out."
        )
    if not streams.arm1:
        notes.append(
            "The bags record no arm 1: its features (`observation.arm1.*`, `command.arm1.*`) are left out."
        )
    for arm in streams.arms:
        if not streams.joints[arm]:
            notes.append(f"No joint state of {arm} was recorded: `observation.{arm}.joints` is zero.")
        source = "its servo_cp command" if streams.servo[arm] else "its setpoint_cp at the next frame"
        what = "`action`" if arm == "arm2" else "`command.arm1.pose`"
        notes.append(f"{what} ({arm}'s command for t+1) is {source}.")
    if set(IMAGE_KEYS) - set(bag_features(streams)) or not streams.arm1:
        notes.append(
            "With fewer features than the release, this dataset merges only with bag datasets like it."
        )
    notes.append(
        "The release's red-cross detections and camera calibration (`observation.target.*`, "
        "`observation.calibration.*`) are zero, and `source.trial` is 0: not a d-lfd trial."
    )
    return notes


def feature_sources(streams: DatasetStreams) -> dict[str, str]:
    """Feature key -> where a bag dataset's values come from (stream and frame), for the card."""
    sources = {key: "zero (the d-lfd release only)" for key in RELEASE_ONLY}
    sources[SETPOINT_VALID] = "1 (the dVRK reports its setpoint)"
    sources[SOURCE_TRIAL] = f"{NOT_A_TRIAL} (not a d-lfd trial)"
    for arm in streams.arms:
        command = f"{arm}.servo_cp" if streams.servo[arm] else f"{arm}.setpoint_cp"
        pose, setpoint, action = (
            (STATE, SETPOINT, ACTION) if arm == "arm2" else (ARM1_POSE, ARM1_SETPOINT, "command.arm1.pose")
        )
        sources[pose] = f"{arm}.measured_cp at t"
        sources[setpoint] = f"{arm}.setpoint_cp at t"
        sources[action] = f"{command} at t+1"
        sources[f"observation.{arm}.pose_matrix"] = f"{arm}.measured_cp at t, as [R|t]"
        sources[f"command.{arm}.pose_matrix"] = f"{command} at t+1, as [R|t]"
        js = f"{arm}.measured_js"
        sources[f"observation.{arm}.joints"] = (
            f"{js} at t (first six)" if streams.joints[arm] else "zero (not recorded)"
        )
    return sources
