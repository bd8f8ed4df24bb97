"""A dvrk recording (lerobot-record, lerobot-rollout) rewritten with the converted release's features.

LeRobot records a robot's floats as one `observation.state` named after its keys, and the action under
the robot's action keys. This rewrites a recording into `schema.dataset_features()`, the features of
every `lerobot-dvrk convert`, so that LeRobot merges the two (it merges only datasets with equal
features) and a policy trained on either reads the other:

- the recorded vectors split by name into observation.state, the setpoints and their flag, arm 1's pose
  and setpoint, the joints (zero where the robot did not read them), the action renamed;
- quaternions in the release's convention: qw >= 0 on an episode's first frame and continuous after it,
  setpoints and commands with the sign nearer the measured pose's at the same frame;
- computed as the release computes them: the pose matrices from the poses, arm 1's command for t+1
  from its setpoint at t+1 (at the last frame, the setpoint in force), arm 2's command matrix from the
  action;
- what only the release has (the red-cross detections, the cameras' calibration) zero, and `source.trial`
  0 (`schema.NOT_A_TRIAL`): recorded elsewhere.

The videos are copied as they are (same keys, size, codec), the rest written again by LeRobot's
metadata API, stats included. Nothing is written at the destination unless all of it is.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import datasets
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from lerobot_dvrk.core.geometry import align_signs, make_continuous
from lerobot_dvrk.core.lerobot_compat.recordings import EpisodeWriter, hf_features, vector_stats
from lerobot_dvrk.core.schema import (
    ACTION,
    ARM1_POSE,
    ARM1_SETPOINT,
    FPS,
    IMAGE_KEYS,
    NOT_A_TRIAL,
    RELEASE_ONLY,
    ROBOT_TYPE,
    SETPOINT,
    SOURCE_TRIAL,
    STATE,
    dataset_features,
)
from lerobot_robot_dvrk.features import JOINT_FEATURES, dataset_vectors, recorded_action
from lerobot_robot_dvrk.poses import matrix_rows

DATA_FILE = "data/chunk-000/file-000.parquet"
DEFAULT_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")


class RecordingError(ValueError):
    """A dataset that is not a recording of the dvrk robot, or that cannot be rewritten."""


@dataclass(frozen=True)
class Rewritten:
    root: Path
    episodes: int
    frames: int


def rewrite_recording(recording: Path, out: Path, repo_id: str | None = None) -> Rewritten:
    """Rewrite the recording at `recording` into a new dataset at `out` (which must not exist)."""
    recording, out = Path(recording), Path(out)
    if out.exists():
        raise RecordingError(f"{out} exists: give a new folder")
    info = _read_info(recording)
    features = dataset_features()
    episodes = _read_episodes(recording)
    table = _read_data(recording)
    state_names = info["features"]["observation.state"]["names"]
    action_names = info["features"][ACTION]["names"]
    tasks = pq.read_table(recording / "meta" / "tasks.parquet").to_pandas()
    task_of_index = {int(i): str(t) for t, i in zip(tasks.index, tasks["task_index"], strict=True)}

    work = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        root = work / "dataset"
        writer = EpisodeWriter(repo_id or f"local/{out.name}", FPS, features, ROBOT_TYPE, root)
        shutil.copytree(recording / "videos", root / "videos")
        keys = [*_vector_keys(features), *DEFAULT_COLUMNS]
        columns: dict[str, list[np.ndarray]] = {key: [] for key in keys}
        total = 0
        for episode in episodes:
            index = int(episode["episode_index"])
            rows = _episode_rows(table, index)
            n = len(rows["frame_index"])
            vectors = episode_vectors(rows["observation.state"], state_names, rows[ACTION], action_names)
            for key, values in vectors.items():
                columns[key].append(values)
            for key in DEFAULT_COLUMNS:
                columns[key].append(rows[key])
            # every numeric column's stats, LeRobot's index columns too, as its save_episode computes them
            numeric = {**vectors, **{key: np.asarray(rows[key]) for key in DEFAULT_COLUMNS}}
            stats = vector_stats({k: v.reshape(n, -1) for k, v in numeric.items()}, writer.features)
            stats.update(_image_stats(episode))
            located = {k: v for k, v in episode.items() if k.startswith("videos/")}
            located.update({"data/chunk_index": 0, "data/file_index": 0})
            episode_tasks = sorted({task_of_index[int(t)] for t in rows["task_index"]})
            writer.add(index, n, episode_tasks, stats, located)
            total += n
        writer.close()
        _write_data(root / DATA_FILE, columns, writer.features)
        _copy_video_info(recording, root)
        root.rename(out)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return Rewritten(out, len(episodes), total)


def episode_vectors(
    state: np.ndarray, state_names: list[str], action: np.ndarray, action_names: list[str]
) -> dict[str, np.ndarray]:
    """Every vector feature of the release for one recorded episode, from its merged state and action."""
    n = len(state)
    split = {k: v.astype(np.float64) for k, v in dataset_vectors(state, state_names).items()}
    arm2 = _canonical(split[STATE])
    arm1 = _canonical(split[ARM1_POSE])
    setpoint2 = align_signs(split[SETPOINT], arm2)
    setpoint1 = align_signs(split[ARM1_SETPOINT], arm1)
    command2 = align_signs(recorded_action(action, action_names).astype(np.float64), arm2)
    command1 = align_signs(np.concatenate([setpoint1[1:], setpoint1[-1:]]), arm1)
    features = dataset_features()
    vectors = {
        STATE: arm2,
        ACTION: command2,
        SETPOINT: setpoint2,
        ARM1_POSE: arm1,
        ARM1_SETPOINT: setpoint1,
        "observation.setpoint_valid": split["observation.setpoint_valid"],
        "observation.arm1.pose_matrix": matrix_rows(arm1),
        "observation.arm2.pose_matrix": matrix_rows(arm2),
        "command.arm1.pose": command1,
        "command.arm1.pose_matrix": matrix_rows(command1),
        "command.arm2.pose_matrix": matrix_rows(command2),
    }
    for key in JOINT_FEATURES:
        vectors[key] = split.get(key, np.zeros((n, features[key]["shape"][0])))
    for key in RELEASE_ONLY:
        vectors[key] = np.zeros((n, features[key]["shape"][0]))
    keys = [key for key in _vector_keys(features) if key != SOURCE_TRIAL]
    out = {key: np.asarray(vectors[key], dtype=np.float32) for key in keys}
    out[SOURCE_TRIAL] = np.full((n, 1), NOT_A_TRIAL, dtype=np.int64)
    return out


def _canonical(poses: np.ndarray) -> np.ndarray:
    """qw >= 0 on the first frame and continuous after it (the robot already sends unit quaternions:
    normalising them again would move float32 values by a rounding step)."""
    return np.concatenate([poses[:, :3], make_continuous(poses[:, 3:])], axis=1)


def _vector_keys(features: dict) -> list[str]:
    return [k for k, v in features.items() if v["dtype"] not in ("video", "image")]


def _read_info(recording: Path) -> dict:
    path = recording / "meta" / "info.json"
    if not path.is_file():
        raise RecordingError(f"{recording}: no meta/info.json: not a LeRobot dataset")
    info = json.loads(path.read_text())
    where = f"{recording}"
    if info.get("robot_type") != ROBOT_TYPE:
        raise RecordingError(f"{where}: recorded with robot type {info.get('robot_type')!r}, not dvrk")
    if info.get("fps") != FPS:
        raise RecordingError(f"{where}: recorded at {info.get('fps')} fps; the dataset's rate is {FPS}")
    features = info["features"]
    if "observation.state" not in features or ACTION not in features:
        raise RecordingError(f"{where}: no observation.state or action: not a recording of the dvrk robot")
    if SOURCE_TRIAL in features:
        raise RecordingError(f"{where}: already has the release's features (source.trial)")
    missing = [k for k in IMAGE_KEYS if k not in features or features[k]["dtype"] != "video"]
    if missing:
        raise RecordingError(
            f"{where}: lacks the camera video(s) {missing}: the release's features need all six cameras"
        )
    return info


def _read_episodes(recording: Path) -> list[dict]:
    files = sorted((recording / "meta" / "episodes").glob("chunk-*/file-*.parquet"))
    if not files:
        raise RecordingError(f"{recording}: no episodes recorded")
    rows = [row for f in files for row in pq.read_table(f).to_pylist()]
    return sorted(rows, key=lambda r: int(r["episode_index"]))


def _read_data(recording: Path) -> pa.Table:
    files = sorted((recording / "data").glob("chunk-*/file-*.parquet"))
    return pa.concat_tables([pq.read_table(f) for f in files])


def _episode_rows(table: pa.Table, index: int) -> dict[str, np.ndarray]:
    mask = np.asarray(table.column("episode_index").to_numpy()) == index
    picked = table.filter(pa.array(mask))
    order = np.argsort(picked.column("frame_index").to_numpy(), kind="stable")
    rows = {}
    for key in ("observation.state", ACTION):
        rows[key] = np.stack(picked.column(key).to_numpy(zero_copy_only=False))[order]
    for key in DEFAULT_COLUMNS:
        rows[key] = np.asarray(picked.column(key).to_numpy())[order]
    return rows


def _image_stats(episode: dict) -> dict[str, dict[str, np.ndarray]]:
    stats: dict[str, dict[str, np.ndarray]] = {}
    for column, value in episode.items():
        if column.startswith("stats/observation.images."):
            _, key, stat = column.split("/")
            stats.setdefault(key, {})[stat] = np.asarray(value)
    return stats


def _write_data(path: Path, columns: dict[str, list[np.ndarray]], features: dict) -> None:
    joined = {k: np.concatenate(v) for k, v in columns.items()}
    joined = {k: v[:, 0] if v.ndim == 2 and v.shape[1] == 1 else v for k, v in joined.items()}
    hf = hf_features(features)
    table = datasets.Dataset.from_dict({k: joined[k] for k in hf}, features=hf, split="train")
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table.with_format("arrow")[:], path, compression="snappy", use_dictionary=True)


def _copy_video_info(recording: Path, root: Path) -> None:
    """The video features' `info` (codec, size, pixel format) as the recording's files have it."""
    source = json.loads((recording / "meta" / "info.json").read_text())["features"]
    path = root / "meta" / "info.json"
    info = json.loads(path.read_text())
    for key in IMAGE_KEYS:
        info["features"][key]["info"] = source[key].get("info", {})
    path.write_text(json.dumps(info, indent=4))
