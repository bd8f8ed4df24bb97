"""Raw trial -> synced episode: every raw check of a trial, then its dataset vectors and frame sources.

A conversion first inspects every selected trial (`inspect_trial`: files, robot log, video headers and
frame counts, start offset), so that bad input is reported, all of it, before any frame is encoded;
only then are the episodes built (`synced_episode`), with the dataset-wide layout that the inspected
trials decide (how many rows field g has at most).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import av
import numpy as np

from lerobot_dvrk.core.geometry import align_signs, matrices_to_poses
from lerobot_dvrk.core.schema import (
    ACTION,
    ARM1_POSE,
    ARM1_SETPOINT,
    ARMS,
    CALIBRATION_INTRINSICS,
    CAMERAS,
    SETPOINT,
    SETPOINT_VALID,
    SOURCE_TRIAL,
    STATE,
    TARGET_PIXELS_EXTRA,
    VIDEO_HEIGHT,
    VIDEO_WIDTH,
    calibration_pose_key,
    extra_target_rows_for,
    vector_features,
)
from lerobot_dvrk.core.trials import authors_split
from lerobot_dvrk_conversion.calibration import CameraCalibration
from lerobot_dvrk_conversion.episode_source import EpisodeSource, EpisodeVideos, FrameSource
from lerobot_dvrk_conversion.errors import RawDataError
from lerobot_dvrk_conversion.raw_layout import TrialFiles
from lerobot_dvrk_conversion.robot_log import RobotLog, read_robot_log
from lerobot_dvrk_conversion.sync import MAX_SAMPLE_RATE_HZ, implied_sample_rate, sample_frame_indices
from lerobot_dvrk_conversion.video_io import iter_indexed_frames, probe_video


@dataclass(frozen=True)
class RawTrial:
    """One trial whose raw inputs have all been read and checked; no frame decoded yet."""

    trial: int
    log: RobotLog
    frame_indices: np.ndarray  # (N,) source video frame of each robot sample
    source_videos: dict[str, Path]  # camera -> source mp4
    source_frame_count: int
    start_offset_s: float


@dataclass(frozen=True)
class TrialVideo(FrameSource):
    """One camera of a trial: its source mp4 decoded, each sample's frame picked by the sync rule (a
    frame shown for two samples comes twice, the same object; one between samples not at all)."""

    trial: int
    path: Path
    frame_indices: np.ndarray
    source_frame_count: int

    @property
    def num_frames(self) -> int:
        return len(self.frame_indices)

    def frames(self) -> Iterator[av.VideoFrame]:
        """Decoded from the keyframe before the first sample's frame to the end of the file, each frame's
        size checked, and that every frame to the end decodes."""
        repeats = np.bincount(self.frame_indices, minlength=self.source_frame_count)
        decoded = 0
        for index, frame in iter_indexed_frames(self.path, int(self.frame_indices[0]), self.trial):
            if (frame.height, frame.width) != (VIDEO_HEIGHT, VIDEO_WIDTH):
                raise RawDataError(
                    self.trial,
                    self.path,
                    f"frame size {frame.width}x{frame.height}, expected {VIDEO_WIDTH}x{VIDEO_HEIGHT}",
                )
            if index < len(repeats):
                for _ in range(repeats[index]):
                    yield frame
            decoded = index + 1
        if decoded != self.source_frame_count:
            raise RawDataError(
                self.trial,
                self.path,
                f"decoded {decoded} frames but the file holds {self.source_frame_count} (truncated?)",
            )


def inspect_trial(files: TrialFiles, start_offset_s: float | None, expected_samples: int | None) -> RawTrial:
    """Every check of one trial's raw inputs; a RawDataError names the trial and file of the first problem."""
    files.check_complete()
    if start_offset_s is None:
        raise RawDataError(
            files.trial,
            files.video(CAMERAS[0]),
            "no known video start offset for this trial: pass --start-offset TRIAL=SECONDS",
        )
    log = read_robot_log(files.data_mat, files.trial, expected_samples)
    frame_count = _common_frame_count(files)
    rate = implied_sample_rate(log.num_samples, frame_count, start_offset_s)
    if rate > MAX_SAMPLE_RATE_HZ:
        raise RawDataError(
            files.trial,
            files.video(CAMERAS[0]),
            f"too few video frames after the {start_offset_s} s start offset: {frame_count} frames for "
            f"{log.num_samples} robot samples would be {rate:.1f} samples/s (at most {MAX_SAMPLE_RATE_HZ:g})",
        )
    return RawTrial(
        trial=files.trial,
        log=log,
        frame_indices=sample_frame_indices(log.num_samples, frame_count, start_offset_s),
        source_videos={camera: files.video(camera) for camera in CAMERAS},
        source_frame_count=frame_count,
        start_offset_s=start_offset_s,
    )


def _common_frame_count(files: TrialFiles) -> int:
    """The six videos' common frame count, each checked to hold frames of the dataset's size."""
    counts = {}
    for camera in CAMERAS:
        probe = probe_video(files.video(camera), files.trial)
        if (probe.width, probe.height) != (VIDEO_WIDTH, VIDEO_HEIGHT):
            raise RawDataError(
                files.trial,
                files.video(camera),
                f"frame size {probe.width}x{probe.height}, expected {VIDEO_WIDTH}x{VIDEO_HEIGHT}",
            )
        counts[camera] = probe.frames
    if len(set(counts.values())) != 1:
        odd = min(counts, key=lambda c: list(counts.values()).count(counts[c]))
        raise RawDataError(files.trial, files.video(odd), f"cameras disagree on frame count: {counts}")
    count = counts[CAMERAS[0]]
    if count == 0:
        raise RawDataError(files.trial, files.video(CAMERAS[0]), "video has no frames")
    return count


def trial_videos(raw: RawTrial, fingerprint: dict | None = None) -> EpisodeVideos:
    """What encoding a trial needs: each camera's frames by the sync rule."""
    cameras = {
        camera: TrialVideo(raw.trial, path, raw.frame_indices, raw.source_frame_count)
        for camera, path in raw.source_videos.items()
    }
    return EpisodeVideos(f"trial {raw.trial}", cameras, fingerprint or {})


def synced_episode(
    raw: RawTrial,
    calibration: dict[str, CameraCalibration],
    extra_target_rows: int,
    fingerprint: dict | None = None,
) -> EpisodeSource:
    """The dataset episode of an inspected trial, field g padded to `extra_target_rows` further rows."""
    videos = trial_videos(raw, fingerprint)
    return EpisodeSource(
        name=videos.name,
        vectors=episode_vectors(raw.log, calibration, extra_target_rows),
        cameras=videos.cameras,
        columns={
            "trial": raw.trial,
            "split": authors_split(raw.trial),
            "source_frame_count": raw.source_frame_count,
            "video_start_offset_s": raw.start_offset_s,
        },
        fingerprint=videos.fingerprint,
    )


def build_episode(
    files: TrialFiles,
    start_offset_s: float | None,
    calibration: dict[str, CameraCalibration],
    expected_samples: int | None = None,
    extra_target_rows: int | None = None,
) -> EpisodeSource:
    """One trial inspected and built on its own (default layout: the dataset-wide width of field g)."""
    raw = inspect_trial(files, start_offset_s, expected_samples)
    rows = (
        extra_target_rows_for(raw.log.max_extra_target_rows)
        if extra_target_rows is None
        else extra_target_rows
    )
    return synced_episode(raw, calibration, rows)


def _matrix_rows(transforms: np.ndarray) -> np.ndarray:
    """(N, 4, 4) -> (N, 12): rotation row-major, then translation (schema.MATRIX_NAMES)."""
    return np.concatenate([transforms[:, :3, :3].reshape(-1, 9), transforms[:, :3, 3]], axis=1)


def setpoints(poses: np.ndarray, commands: np.ndarray) -> np.ndarray:
    """The setpoint in force at each sample: the command issued one sample earlier, the measured pose
    at the first sample (nothing commanded yet); quaternion signs continuous with `poses`."""
    return align_signs(np.concatenate([poses[:1], commands[:-1]]), poses)


def _extra_target_pixels(log: RobotLog, extra_rows: int) -> np.ndarray:
    """(N, 2 * extra_rows + 1): each sample's further rows of field g, zero-padded, then their count."""
    out = np.zeros((log.num_samples, 2 * extra_rows + 1))
    for k, rows in enumerate(log.target_extra_rows):
        out[k, : rows.size] = rows.reshape(-1)
        out[k, -1] = len(rows)
    return out


def episode_vectors(
    log: RobotLog, calibration: dict[str, CameraCalibration], extra_target_rows: int
) -> dict[str, np.ndarray]:
    f = log.fields
    n = log.num_samples
    if log.max_extra_target_rows > extra_target_rows:
        raise ValueError(f"trial {log.trial} has {log.max_extra_target_rows} further rows of field g")
    arm2_pose = matrices_to_poses(f["d"])
    arm1_pose = matrices_to_poses(f["c"])
    arm2_command = align_signs(matrices_to_poses(f["f"]), arm2_pose)
    arm1_command = align_signs(matrices_to_poses(f["e"]), arm1_pose)
    vectors = {
        STATE: arm2_pose,
        ACTION: arm2_command,
        SETPOINT: setpoints(arm2_pose, arm2_command),
        ARM1_POSE: arm1_pose,
        ARM1_SETPOINT: setpoints(arm1_pose, arm1_command),
        SETPOINT_VALID: (np.arange(n) > 0).astype(np.float64)[:, None],
        "observation.arm1.joints": f["a"][:, :, 0],
        "observation.arm2.joints": f["b"][:, :, 0],
        "observation.arm1.pose_matrix": _matrix_rows(f["c"]),
        "observation.arm2.pose_matrix": _matrix_rows(f["d"]),
        "observation.target.pixels": f["g"].reshape(n, 12),
        TARGET_PIXELS_EXTRA: _extra_target_pixels(log, extra_target_rows),
        "observation.target.position": f["h"][:, 0, :],
        "command.arm1.pose": arm1_command,
        "command.arm1.pose_matrix": _matrix_rows(f["e"]),
        "command.arm2.pose_matrix": _matrix_rows(f["f"]),
    }
    for arm in ARMS:
        poses = np.concatenate([calibration[camera].pose_vector(arm) for camera in CAMERAS])
        vectors[calibration_pose_key(arm)] = np.tile(poses, (n, 1))
    intrinsics = np.concatenate([calibration[camera].intrinsics_vector() for camera in CAMERAS])
    vectors[CALIBRATION_INTRINSICS] = np.tile(intrinsics, (n, 1))
    vectors[SOURCE_TRIAL] = np.full((n, 1), log.trial)
    features = vector_features(extra_target_rows)
    assert list(vectors) == [f.key for f in features], (
        "episode vectors out of step with schema.vector_features"
    )
    return {f.key: vectors[f.key].astype(f.dtype) for f in features}
