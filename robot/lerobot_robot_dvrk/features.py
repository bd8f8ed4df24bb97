"""The robot's observation and action keys, and which dataset feature each one belongs to.

LeRobot's recording merges every float a robot observes into one `observation.state`, named after the
robot's keys, and its rollout hands a policy only the floats named `*.pos` or `*.vel`. So every float
key ends in `.pos`, and the keys are ordered so that the merged vector starts with the dataset's
`observation.state` (arm 2's pose) followed by `schema.ENVIRONMENT_STATE` (the setpoints, the flag,
arm 1's pose and setpoint), then the joints: the layout the policies unpack. `dataset_vectors` turns a
merged vector back into the dataset's features by the names LeRobot recorded.

Action keys (`x.pos` ... `qw.pos`, arm 2's commanded pose) differ from every observation key, so that a
dict of observed positions sent back as an action (what LeRobot's return-to-initial-position does) is
refused instead of moving the arm. An action under the dataset's own names (`x` ... `qw`, what
lerobot-replay sends from a converted episode) is taken too.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from lerobot_dvrk.core.schema import (
    ACTION,
    ARM1_POSE,
    ARM1_SETPOINT,
    ENVIRONMENT_STATE,
    JOINT_NAMES,
    POSE_NAMES,
    SETPOINT,
    SETPOINT_VALID,
    STATE,
)

ARM1_JOINTS = "observation.arm1.joints"
ARM2_JOINTS = "observation.arm2.joints"

_GROUP = {
    STATE: "arm2",
    SETPOINT: "arm2.setpoint",
    SETPOINT_VALID: "setpoint",
    ARM1_POSE: "arm1",
    ARM1_SETPOINT: "arm1.setpoint",
    ARM1_JOINTS: "arm1",
    ARM2_JOINTS: "arm2",
}
_NAMES = {SETPOINT_VALID: ["valid"], ARM1_JOINTS: JOINT_NAMES, ARM2_JOINTS: JOINT_NAMES}

KINEMATIC_FEATURES: tuple[str, ...] = (STATE, *(key for key, _ in ENVIRONMENT_STATE))
"""The dataset features a live robot always observes, in the order of its merged state vector."""
JOINT_FEATURES: tuple[str, ...] = (ARM1_JOINTS, ARM2_JOINTS)


def feature_names(feature: str) -> list[str]:
    """The dataset's names of one feature's numbers."""
    return list(_NAMES.get(feature, POSE_NAMES))


def robot_keys(feature: str) -> list[str]:
    """The robot's float keys of one dataset feature, e.g. `arm2.setpoint.x.pos`."""
    return [f"{_GROUP[feature]}.{name}.pos" for name in feature_names(feature)]


def observed_features(with_joints: bool) -> tuple[str, ...]:
    return KINEMATIC_FEATURES + (JOINT_FEATURES if with_joints else ())


def state_keys(with_joints: bool) -> list[str]:
    """Every float key the robot observes, in order: the names of LeRobot's merged observation.state."""
    return [key for feature in observed_features(with_joints) for key in robot_keys(feature)]


ACTION_KEYS: tuple[str, ...] = tuple(f"{name}.pos" for name in POSE_NAMES)
"""The robot's action: arm 2's commanded pose [x, y, z (m), qx, qy, qz, qw]."""


def action_pose(action: Mapping[str, object]) -> np.ndarray:
    """The 7-vector of an action dict; ValueError unless its keys are exactly ACTION_KEYS (or exactly the
    dataset's POSE_NAMES)."""
    for keys in (ACTION_KEYS, POSE_NAMES):
        if set(action) == set(keys):
            return np.array([float(action[key]) for key in keys], dtype=np.float64)
    extra = sorted(set(action) - set(ACTION_KEYS))
    missing = sorted(set(ACTION_KEYS) - set(action))
    raise ValueError(
        f"an action of the dvrk robot has exactly the keys {list(ACTION_KEYS)} (arm 2's commanded "
        f"pose); got {len(extra)} other key(s) {extra[:4]} and lacks {missing[:4]}"
    )


def action_dict(pose: np.ndarray) -> dict[str, float]:
    return {key: float(value) for key, value in zip(ACTION_KEYS, pose, strict=True)}


def dataset_vectors(state: np.ndarray, state_names: Sequence[str]) -> dict[str, np.ndarray]:
    """A recording's merged (T, n) observation.state, named `state_names`, split into the dataset's
    features by name; the joints only where the recording has them."""
    column = {name: i for i, name in enumerate(state_names)}
    vectors: dict[str, np.ndarray] = {}
    for feature in observed_features(with_joints=True):
        keys = robot_keys(feature)
        if feature in JOINT_FEATURES and not all(k in column for k in keys):
            continue
        missing = [k for k in keys if k not in column]
        if missing:
            raise ValueError(
                f"the recording's observation.state lacks {missing[:3]}: not recorded with --robot.type=dvrk"
            )
        vectors[feature] = np.asarray(state, dtype=np.float32)[:, [column[k] for k in keys]]
    return vectors


def recorded_action(action: np.ndarray, action_names: Sequence[str]) -> np.ndarray:
    """A recording's (T, 7) `action` in POSE_NAMES order, from the names LeRobot recorded."""
    column = {name: i for i, name in enumerate(action_names)}
    missing = [k for k in ACTION_KEYS if k not in column]
    if missing:
        raise ValueError(f"the recording's {ACTION} lacks {missing}: not recorded with --robot.type=dvrk")
    return np.asarray(action, dtype=np.float32)[:, [column[k] for k in ACTION_KEYS]]
