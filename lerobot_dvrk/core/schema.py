"""The converted dataset's schema: camera names, feature keys, shapes and the names of each axis.

Every other module (converter, policies, evaluation) reads feature keys from here, so the
contract between them lives in one place.
"""

from __future__ import annotations

from dataclasses import dataclass

FPS = 25
"""Robot samples are 23-26 per second once spread over the video (see the shared README); 25 fps
is the videos' native rate and the dataset's nominal rate. Timestamps are frame_index / FPS."""

ROBOT_TYPE = "dvrk"

CAMERAS: tuple[str, ...] = ("p1_left", "p1_right", "p2_left", "p2_right", "p3_left", "p3_right")
"""Cameras 1..6 in the paper's numbering."""

STEREO_PAIRS: tuple[str, ...] = ("p1", "p2", "p3")
ARMS: tuple[str, ...] = ("arm1", "arm2")

VIDEO_HEIGHT = 244
VIDEO_WIDTH = 310

TASK = "Pierce the circular needle through the soft tissue: arm 1 drives the needle, arm 2 holds the tissue"


def image_key(camera: str) -> str:
    return f"observation.images.{camera}"


IMAGE_KEYS: tuple[str, ...] = tuple(image_key(c) for c in CAMERAS)

POSE_NAMES = ["x", "y", "z", "qx", "qy", "qz", "qw"]
"""Pose vectors: position in metres, then a unit quaternion in scalar-last (scipy, Open-H) order,
sign canonical (qw >= 0 on a trial's first sample) and continuous along the trial."""

MATRIX_NAMES = [f"r{r}{c}" for r in range(3) for c in range(3)] + ["tx", "ty", "tz"]
"""3x4 [R|t] matrices, stored as the 3x3 rotation row-major then the translation. The raw 4x4's last
row is checked to be [0, 0, 0, 1] on conversion, so these 12 numbers are the whole matrix."""

JOINT_NAMES = [f"joint_{i}" for i in range(1, 7)]

TARGET_PIXEL_NAMES = [f"cam{i}_{ax}" for i in range(1, 7) for ax in ("u", "v")]
"""Field g rows 1-6: pixel position of the red cross in cameras 1..6 (pixels of the 640x480 capture)."""

TARGET_CAMERA_ROWS = 6
"""Field g has a row per camera, then a number of further rows that varies between and within trials
(the release documents neither how many nor what they hold)."""

TARGET_EXTRA_ROWS = 3
"""The width `observation.target.pixels_extra` has in every dataset whose trials have at most this many
further rows of field g: the full release has 6 to 9 rows, so any subset of it converts to the same
features and conversions merge (LeRobot merges only datasets with equal features). A trial with more
rows widens the feature for its whole conversion, which then merges only with conversions as wide."""


def extra_target_rows_for(most_rows_seen: int) -> int:
    """The dataset-wide width of field g's further rows: TARGET_EXTRA_ROWS, or more if a trial has more."""
    return max(TARGET_EXTRA_ROWS, most_rows_seen)


def target_pixel_extra_names(extra_rows: int) -> list[str]:
    """Field g's rows after the six camera rows, zero-padded to `extra_rows`, then their count."""
    rows = range(TARGET_CAMERA_ROWS + 1, TARGET_CAMERA_ROWS + 1 + extra_rows)
    return [f"row{r}_{ax}" for r in rows for ax in ("u", "v")] + ["num_extra_rows"]


CAPTURE_HEIGHT_WIDTH = (480, 640)
"""The capture the calibration's intrinsics and field g's pixels belong to (the videos are 310x244)."""

CAMERA_INTRINSICS_NAMES = ["fx", "fy", "cx", "cy", "skew", "k1", "k2", "p1", "p2"]
"""Per camera, in pixels of the 640x480 capture (not of the 310x244 videos)."""

SCHEMA_VERSION = 3
"""Version of the feature set below, recorded in a converted dataset's meta/conversion.json and
recognisable from the features alone (`schema_version_of`), since LeRobot's dataset tools drop files
they do not know. 1: the first release (commands for t+1 under observation.*); 2: setpoints in force at
t under observation.*, commands for t+1 under command.*, field g of any height; 3: `source.trial` on
every frame, field g's further rows at least TARGET_EXTRA_ROWS wide."""

STATE = "observation.state"
ACTION = "action"
SETPOINT = "observation.arm2.setpoint"
ARM1_POSE = "observation.arm1.pose"
ARM1_SETPOINT = "observation.arm1.setpoint"
SETPOINT_VALID = "observation.setpoint_valid"
TARGET_PIXELS_EXTRA = "observation.target.pixels_extra"
SOURCE_TRIAL = "source.trial"
"""Per frame, the d-lfd trial the frame comes from; NOT_A_TRIAL for episodes recorded elsewhere (a live
dVRK, a lab's bags). A feature, not an episode column, because LeRobot's dataset tools (delete, split,
merge, remove a feature, recompute stats) carry every feature and rebuild meta/episodes without the
columns they do not know: this is how an edited dataset still knows its trials and the authors' split."""
NOT_A_TRIAL = 0

RELEASE_ONLY: tuple[str, ...] = (
    "observation.target.pixels",
    TARGET_PIXELS_EXTRA,
    "observation.target.position",
    "observation.calibration.pose_arm1",
    "observation.calibration.pose_arm2",
    "observation.calibration.intrinsics",
)
"""Features only the d-lfd release has (its red-cross detections and its cameras' calibration). An
episode recorded elsewhere (source.trial == NOT_A_TRIAL) holds zeros there, so that its dataset has
exactly the release's features and merges with a conversion."""

CALIBRATION_INTRINSICS = "observation.calibration.intrinsics"


def calibration_pose_key(arm: str) -> str:
    """Constant per-frame feature: the pose of every camera in `arm`'s base frame, 7 numbers a camera
    (POSE_NAMES) in CAMERAS order. One feature for all six cameras keeps LeRobot's per-feature metadata
    (and its load time) small; `camera_slice` picks one camera's part."""
    return f"observation.calibration.pose_{arm}"


def camera_slice(camera: str, width: int) -> slice:
    """The part of a per-camera-concatenated calibration vector that belongs to `camera`."""
    i = CAMERAS.index(camera)
    return slice(i * width, (i + 1) * width)


@dataclass(frozen=True)
class VectorFeature:
    """One float32 vector feature: its names, where its numbers come from, and their unit."""

    key: str
    names: list[str]
    source: str
    """Raw field(s) of Data.mat (the paper's letters a..h) and the sample they are taken at."""
    unit: str
    meaning: str
    dtype: str = "float32"


def vector_features(extra_target_rows: int = TARGET_EXTRA_ROWS) -> list[VectorFeature]:
    """Every vector feature in parquet column order. `extra_target_rows`: the width of field g's further
    rows (`extra_target_rows_for` the most any sample of the converted trials has)."""
    features = [
        VectorFeature(
            STATE, POSE_NAMES, "d at t", "m, quaternion", "arm 2 (tissue grasper, controlled) pose"
        ),
        VectorFeature(
            ACTION, POSE_NAMES, "f at t", "m, quaternion", "arm 2 commanded pose for t+1: the label"
        ),
        VectorFeature(
            SETPOINT,
            POSE_NAMES,
            "f at t-1 (d at t = 0)",
            "m, quaternion",
            "arm 2 setpoint in force at t: the command issued at t-1 (the dVRK's setpoint_cp)",
        ),
        VectorFeature(ARM1_POSE, POSE_NAMES, "c at t", "m, quaternion", "arm 1 (needle driver) pose"),
        VectorFeature(
            ARM1_SETPOINT,
            POSE_NAMES,
            "e at t-1 (c at t = 0)",
            "m, quaternion",
            "arm 1 setpoint in force at t: its command issued at t-1",
        ),
        VectorFeature(
            SETPOINT_VALID,
            ["valid"],
            "1 from t = 1 on",
            "flag",
            "1 where the setpoints are commands issued at t-1; 0 at a trial's first sample, where no "
            "command has been issued yet and the setpoints hold the measured poses",
        ),
        VectorFeature("observation.arm1.joints", JOINT_NAMES, "a at t", "rad (m: insertion)", "arm 1 joints"),
        VectorFeature("observation.arm2.joints", JOINT_NAMES, "b at t", "rad (m: insertion)", "arm 2 joints"),
        VectorFeature(
            "observation.arm1.pose_matrix", MATRIX_NAMES, "c at t", "m", "arm 1 pose, the recorded [R|t]"
        ),
        VectorFeature(
            "observation.arm2.pose_matrix", MATRIX_NAMES, "d at t", "m", "arm 2 pose, the recorded [R|t]"
        ),
        VectorFeature(
            "observation.target.pixels",
            TARGET_PIXEL_NAMES,
            "g rows 1-6 at t",
            "px (640x480 capture)",
            "red cross (u, v) in cameras 1..6",
        ),
        VectorFeature(
            TARGET_PIXELS_EXTRA,
            target_pixel_extra_names(extra_target_rows),
            "g rows 7+ at t",
            "px (640x480 capture); count",
            "field g's further rows as recorded (undocumented), zero where a sample has fewer, then "
            "how many the sample has",
        ),
        VectorFeature(
            "observation.target.position",
            ["x", "y", "z"],
            "h at t",
            "mm",
            "red cross w.r.t. the left camera of pair P2, as recorded",
        ),
        VectorFeature(
            "command.arm1.pose",
            POSE_NAMES,
            "e at t",
            "m, quaternion",
            "arm 1 commanded pose for t+1 (a label: not an observation)",
        ),
        VectorFeature(
            "command.arm1.pose_matrix",
            MATRIX_NAMES,
            "e at t",
            "m",
            "arm 1 command for t+1, the recorded [R|t]",
        ),
        VectorFeature(
            "command.arm2.pose_matrix",
            MATRIX_NAMES,
            "f at t",
            "m",
            "arm 2 command for t+1 (= action), the recorded [R|t]",
        ),
    ]
    for arm in ARMS:
        features.append(
            VectorFeature(
                calibration_pose_key(arm),
                [f"{c}.{n}" for c in CAMERAS for n in POSE_NAMES],
                "calibration files",
                "m, quaternion",
                f"every camera's pose in {arm}'s base frame (constant)",
            )
        )
    features.append(
        VectorFeature(
            CALIBRATION_INTRINSICS,
            [f"{c}.{n}" for c in CAMERAS for n in CAMERA_INTRINSICS_NAMES],
            "calibration files",
            "px (640x480 capture)",
            "every camera's intrinsics and distortion (constant)",
        )
    )
    features.append(
        VectorFeature(
            SOURCE_TRIAL,
            ["trial"],
            "the trial folder",
            "trial number",
            f"the d-lfd trial of this frame ({NOT_A_TRIAL}: recorded elsewhere); its split follows from it",
            dtype="int64",
        )
    )
    return features


ENVIRONMENT_STATE: tuple[tuple[str, int], ...] = (
    (SETPOINT, len(POSE_NAMES)),
    (SETPOINT_VALID, 1),
    (ARM1_POSE, len(POSE_NAMES)),
    (ARM1_SETPOINT, len(POSE_NAMES)),
)
"""The observations besides the state and images that a gym env hands over packed, in this order, as
LeRobot's one `observation.environment_state` vector (lerobot-eval forwards no other vector); the
policies' preprocessor unpacks them into these keys."""
ENVIRONMENT_STATE_WIDTH = sum(size for _, size in ENVIRONMENT_STATE)

COMMAND_PREFIX = "command."
"""Features holding commands for t+1 besides `action`: labels LeRobot does not hand a policy (it
reads `observation.*` and `action` only), kept so that nothing of Data.mat is lost."""


def dataset_features(extra_target_rows: int = TARGET_EXTRA_ROWS) -> dict[str, dict]:
    """LeRobot feature dict (without LeRobot's default index/timestamp features)."""
    features: dict[str, dict] = {
        key: {
            "dtype": "video",
            "shape": (VIDEO_HEIGHT, VIDEO_WIDTH, 3),
            "names": ["height", "width", "channels"],
        }
        for key in IMAGE_KEYS
    }
    for feature in vector_features(extra_target_rows):
        features[feature.key] = {
            "dtype": feature.dtype,
            "shape": (len(feature.names),),
            "names": list(feature.names),
        }
    return features


def schema_version_of(features: dict) -> int | None:
    """The schema a dataset's features follow, from the features alone (None: not this converter's)."""
    if SOURCE_TRIAL in features:
        return 3
    if SETPOINT in features:
        return 2
    if "observation.arm2.pose_matrix" in features:
        return 1
    return None
