"""Read the release's camera calibration: every camera's pose in both arms' base frames, and intrinsics.

Sources (shared README): `Eye2HandResult_R{arm}_P{pair}.mat` holds Y_, the 4x4 pose of the LEFT camera of
stereo pair P{pair} in the base frame of arm R{arm}, in mm. The right camera's counterpart is S @ Y_, with
S = [R | T] of `stereoParamsP{pair}.mat` (R as stored) as a 4x4: the authors' own composition, which
reproduces their `calibrationData.csv` right-camera rows. Intrinsics come from the same stereoParams
objects (MATLAB's IntrinsicMatrix is the transpose of K) and are for the 640x480 capture.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import scipy.io

from lerobot_dvrk.core.geometry import (
    MM_PER_M,
    ROTATION_TOLERANCE,
    homogeneous,
    matrices_to_poses,
    poses_to_matrices,
    rotation_defect,
)
from lerobot_dvrk.core.schema import (
    ARMS,
    CALIBRATION_INTRINSICS,
    CAMERA_INTRINSICS_NAMES,
    CAMERAS,
    CAPTURE_HEIGHT_WIDTH,
    POSE_NAMES,
    STEREO_PAIRS,
    calibration_pose_key,
    camera_slice,
)
from lerobot_dvrk_conversion.errors import RawDataError


@dataclass(frozen=True)
class CameraCalibration:
    camera: str
    pose_in_base_mm: dict[str, np.ndarray]  # arm -> 4x4, camera pose in that arm's base frame, mm
    intrinsic_matrix: np.ndarray  # K, 3x3, column-vector convention: [fx s cx; 0 fy cy; 0 0 1]
    radial_distortion: np.ndarray  # k1, k2
    tangential_distortion: np.ndarray  # p1, p2
    image_size: tuple[int, int]  # (height, width) of the capture the intrinsics belong to

    def pose_vector(self, arm: str) -> np.ndarray:
        """[x, y, z (m), qx, qy, qz, qw]: the per-frame calibration feature."""
        transform = self.pose_in_base_mm[arm].copy()
        transform[:3, 3] /= MM_PER_M
        return matrices_to_poses(transform[None])[0]

    def intrinsics_vector(self) -> np.ndarray:
        k = self.intrinsic_matrix
        return np.array(
            [
                k[0, 0],
                k[1, 1],
                k[0, 2],
                k[1, 2],
                k[0, 1],
                *self.radial_distortion,
                *self.tangential_distortion,
            ]
        )

    def to_json(self) -> dict:
        return {
            "pose_in_base_mm": {arm: m.tolist() for arm, m in self.pose_in_base_mm.items()},
            "intrinsic_matrix": self.intrinsic_matrix.tolist(),
            "radial_distortion": self.radial_distortion.tolist(),
            "tangential_distortion": self.tangential_distortion.tolist(),
            "image_size_hw": list(self.image_size),
        }


@dataclass(frozen=True)
class StereoPair:
    rotation: np.ndarray  # RotationOfCamera2 as stored
    translation_mm: np.ndarray  # TranslationOfCamera2
    left: dict
    right: dict  # each: intrinsic_matrix, radial, tangential, image_size

    def extrinsic(self) -> np.ndarray:
        return homogeneous(self.rotation, self.translation_mm)


def calibration_files(raw_dir: Path) -> list[Path]:
    """The release's calibration files: a stereoParameters object per pair, an eye-to-hand pose per arm
    and pair."""
    files = [raw_dir / f"stereoParams{pair.upper()}.mat" for pair in STEREO_PAIRS]
    files += [raw_dir / f"Eye2HandResult_R{a}_{pair.upper()}.mat" for pair in STEREO_PAIRS for a in (1, 2)]
    return files


def check_calibration_files(raw_dir: Path) -> None:
    """Every calibration file is there (reading them takes a second or two: a conversion does it while
    its videos encode)."""
    for path in calibration_files(raw_dir):
        if not path.is_file():
            raise RawDataError(None, path, "calibration file missing")


def read_calibration(raw_dir: Path) -> dict[str, CameraCalibration]:
    """Camera name -> calibration, for all six cameras."""
    calibrations: dict[str, CameraCalibration] = {}
    for index, pair in enumerate(STEREO_PAIRS, start=1):
        stereo = read_stereo_params(raw_dir / f"stereoParams{pair.upper()}.mat")
        eye2hand = {
            arm: read_eye2hand(raw_dir / f"Eye2HandResult_R{a}_{pair.upper()}.mat")
            for a, arm in enumerate(ARMS, 1)
        }
        for side, params in (("left", stereo.left), ("right", stereo.right)):
            poses = {arm: y if side == "left" else stereo.extrinsic() @ y for arm, y in eye2hand.items()}
            camera = f"p{index}_{side}"
            calibrations[camera] = CameraCalibration(camera=camera, pose_in_base_mm=poses, **params)
    assert tuple(calibrations) == CAMERAS
    return calibrations


def read_eye2hand(path: Path) -> np.ndarray:
    try:
        y = np.asarray(scipy.io.loadmat(str(path))["Y_"], dtype=np.float64)
    except FileNotFoundError as err:
        raise RawDataError(None, path, "calibration file missing") from err
    except KeyError as err:
        raise RawDataError(None, path, "no variable Y_ (the eye-to-hand 4x4 pose)") from err
    except Exception as err:
        raise RawDataError(None, path, f"unreadable calibration file ({type(err).__name__}: {err})") from err
    _check_transform(y, path)
    return y


def read_stereo_params(path: Path) -> StereoPair:
    """A MATLAB R2017a `stereoParameters` object, read with mat-io (scipy cannot read MCOS objects)."""
    import matio

    if not path.is_file():
        raise RawDataError(None, path, "calibration file missing")
    try:
        top = matio.load_from_mat(str(path))["stereoParams"].properties["any"][0, 0]
        rotation = np.asarray(top["RotationOfCamera2"], dtype=np.float64).reshape(3, 3)
        translation = np.asarray(top["TranslationOfCamera2"], dtype=np.float64).reshape(3)
        cameras = [_camera_params(top[f"CameraParameters{i}"]) for i in (1, 2)]
    except RawDataError:
        raise
    except Exception as err:
        raise RawDataError(
            None, path, f"not a readable MATLAB stereoParameters object ({type(err).__name__}: {err})"
        ) from err
    pair = StereoPair(rotation=rotation, translation_mm=translation, left=cameras[0], right=cameras[1])
    _check_transform(pair.extrinsic(), path)
    return pair


def _camera_params(obj) -> dict:
    fields = obj.properties["any"][0, 0]
    intrinsic = np.asarray(fields["IntrinsicMatrix"], dtype=np.float64).reshape(3, 3).T
    radial = np.asarray(fields["RadialDistortion"], dtype=np.float64).reshape(-1)
    tangential = np.asarray(fields["TangentialDistortion"], dtype=np.float64).reshape(-1)
    height, width = (int(v) for v in np.asarray(fields["ImageSize"]).reshape(-1)[:2])
    if radial.size != 2 or tangential.size != 2:
        raise ValueError(
            f"expected 2 radial and 2 tangential coefficients, got {radial.size} and {tangential.size}"
        )
    return {
        "intrinsic_matrix": intrinsic,
        "radial_distortion": radial,
        "tangential_distortion": tangential,
        "image_size": (height, width),
    }


def _check_transform(m: np.ndarray, path: Path) -> None:
    if m.shape != (4, 4) or not np.isfinite(m).all():
        raise RawDataError(None, path, f"expected a finite 4x4 transform, got shape {m.shape}")
    if rotation_defect(m[:3, :3]) > ROTATION_TOLERANCE:
        raise RawDataError(None, path, "rotation part is not a rotation")


def dataset_calibration(root: Path) -> dict:
    """A converted dataset's calibration, as meta/calibration.json holds it: that file where the dataset
    has it, else rebuilt from the per-frame `observation.calibration.*` features, which LeRobot's dataset
    tools carry where they drop the file (float32 numbers then, `"rebuilt_from_features": true`).
    Raises FileNotFoundError when neither is there."""
    root = Path(root)
    saved = root / "meta" / "calibration.json"
    if saved.is_file():
        return json.loads(saved.read_text())
    keys = [calibration_pose_key(arm) for arm in ARMS] + [CALIBRATION_INTRINSICS]
    files = sorted((root / "data").glob("*/*.parquet"))
    if not files or not set(keys) <= set(pq.read_schema(files[0]).names):
        raise FileNotFoundError(f"{root}: no meta/calibration.json and no observation.calibration.* features")
    first = pq.read_table(files[0], columns=keys).slice(0, 1).to_pylist()[0]
    cameras = {}
    for camera in CAMERAS:
        poses = {}
        for arm in ARMS:
            pose = np.asarray(first[calibration_pose_key(arm)], dtype=np.float64)[
                camera_slice(camera, len(POSE_NAMES))
            ]
            matrix = poses_to_matrices(pose[None])[0]
            matrix[:3, 3] *= MM_PER_M
            poses[arm] = matrix.tolist()
        fx, fy, cx, cy, skew, k1, k2, p1, p2 = np.asarray(first[CALIBRATION_INTRINSICS], dtype=np.float64)[
            camera_slice(camera, len(CAMERA_INTRINSICS_NAMES))
        ]
        cameras[camera] = {
            "pose_in_base_mm": poses,
            "intrinsic_matrix": [[fx, skew, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]],
            "radial_distortion": [k1, k2],
            "tangential_distortion": [p1, p2],
            "image_size_hw": list(CAPTURE_HEIGHT_WIDTH),
        }
    return {"rebuilt_from_features": True, "cameras": cameras}
