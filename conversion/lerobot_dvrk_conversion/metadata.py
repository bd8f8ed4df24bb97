"""What a conversion records beside LeRobot's own files: calibration, provenance, the authors' splits.

`meta/calibration.json` holds the full calibration (matrices as recorded, mm) and is downloaded with the
rest of `meta/` by `LeRobotDataset(repo_id)`; policies read the same numbers from the constant per-frame
`observation.calibration.*` features, so nothing extra is needed at training time. `meta/conversion.json`
says how the dataset was made (converter and schema version, source, trials, codec, layout).
"""

from __future__ import annotations

import json
from pathlib import Path

from lerobot_dvrk.core.lerobot_compat import LEROBOT_VERSION
from lerobot_dvrk.core.schema import CAMERAS, SCHEMA_VERSION
from lerobot_dvrk.core.trials import authors_split
from lerobot_dvrk_conversion.calibration import CameraCalibration

CALIBRATION_JSON = "meta/calibration.json"
CONVERSION_JSON = "meta/conversion.json"
INFO_JSON = "meta/info.json"

FRAME_CONVENTIONS = (
    "pose_in_base_mm[arm] is the 4x4 homogeneous pose of the camera in that arm's base frame as the "
    "authors' hand-eye calibration gives it (Eye2HandResult_R{arm}_P{pair}.mat, variable Y_, for left "
    "cameras); right cameras use S @ Y_, S = [RotationOfCamera2 | TranslationOfCamera2] of the pair's "
    "stereoParameters as stored (the authors' own composition: it reproduces their calibrationData.csv "
    "right-camera rows). Translations in mm here; the per-frame features observation.calibration.pose_<arm> "
    "carry the same poses as [x, y, z (m), qx, qy, qz, qw]. Intrinsics: K in the column-vector convention "
    "(the transpose of MATLAB's IntrinsicMatrix), distortion k1 k2 p1 p2, for the 640x480 capture; how the "
    "310x244 videos were scaled or cropped from it is not documented by the authors."
)


def write_release_metadata(
    root: Path,
    calibration: dict[str, CameraCalibration],
    report,
    provenance: dict,
    vcodec: str,
    version: str,
    start_offsets: dict[str, float],
    extra_target_rows: int,
) -> None:
    """meta/calibration.json and meta/conversion.json."""
    calib = {"conventions": FRAME_CONVENTIONS, "cameras": {c: calibration[c].to_json() for c in CAMERAS}}
    (root / CALIBRATION_JSON).write_text(json.dumps(calib, indent=2))
    conversion = {
        "converter": f"lerobot-dvrk {version}",
        "schema_version": SCHEMA_VERSION,
        "lerobot": str(LEROBOT_VERSION),
        "source": provenance,
        "trials": report.trials,
        "skipped_trials": {str(t): reason for t, reason in report.skipped.items()},
        "video_start_offsets_s": start_offsets,
        "vcodec": vcodec,
        "target_pixel_extra_rows": extra_target_rows,
    }
    (root / CONVERSION_JSON).write_text(json.dumps(conversion, indent=2))


def authors_splits(trials: list[int]) -> dict[str, str]:
    """LeRobot's `splits` ("name": "first:end" episode range) for episodes in trial order: the authors'
    train (trials 1-50) and test (51-60) trials, each a contiguous range because trials ascend."""
    splits: dict[str, str] = {}
    for name in ("train", "test"):
        episodes = [i for i, trial in enumerate(trials) if authors_split(trial) == name]
        if episodes:
            splits[name] = f"{episodes[0]}:{episodes[-1] + 1}"
    return splits


def read_conversion(root: Path) -> dict:
    """A converted dataset's meta/conversion.json ({} for a dataset this converter did not write)."""
    path = Path(root) / CONVERSION_JSON
    return json.loads(path.read_text()) if path.is_file() else {}
