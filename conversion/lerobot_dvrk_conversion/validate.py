"""`lerobot-dvrk validate ROOT`: the checks a dataset of this schema must pass, also run by every conversion.

Two kinds of findings. A *problem* means the dataset is broken: rows, indices, frames, stats or features
that disagree with each other or with the schema. A *note* says what the dataset lacks and what still
works without it: the files and columns LeRobot's dataset tools (`lerobot-edit-dataset`) drop because
they do not know them (meta/conversion.json, meta/calibration.json, the card, the per-episode `trial` and
`split` columns), the `splits` those tools reset, a removed feature, or what a recording made outside the
release does not have. The trials and the authors' split travel in the `source.trial` feature and the
calibration in the `observation.calibration.*` features, which every tool carries, so the notes say
where each still comes from.

Everything is read with pyarrow, numpy and PyAV; loading through LeRobot (`load=True`, what the command
does) is the one check that imports it. Video frames are counted per episode either by decoding every
frame (`decode_all`, the command's default) or from the container's packets, one per frame (what a
conversion runs on the files its encoder has just written and counted).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import av
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from lerobot_dvrk.core.lerobot_compat import formats
from lerobot_dvrk.core.progress import progress
from lerobot_dvrk.core.schema import (
    ACTION,
    ARM1_POSE,
    ARM1_SETPOINT,
    CAMERAS,
    IMAGE_KEYS,
    NOT_A_TRIAL,
    RELEASE_ONLY,
    SCHEMA_VERSION,
    SETPOINT,
    SETPOINT_VALID,
    SOURCE_TRIAL,
    STATE,
    TARGET_PIXELS_EXTRA,
    dataset_features,
    schema_version_of,
)
from lerobot_dvrk.core.trials import authors_split
from lerobot_dvrk_conversion.metadata import CALIBRATION_JSON, CONVERSION_JSON, authors_splits

_TS_TOL = 1e-4  # float32 timestamps

POLICY_INPUTS = (STATE, ACTION, SETPOINT, SETPOINT_VALID, ARM1_POSE, ARM1_SETPOINT)
"""The vectors the dvrk policies read at their defaults (besides the cameras)."""


@dataclass
class Validation:
    problems: list[str] = field(default_factory=list)
    """What is broken: a non-empty list fails the dataset."""
    notes: list[str] = field(default_factory=list)
    """What the dataset lacks, and what still works without it."""


def validate_dataset(
    root: Path | str, repo_id: str | None = None, decode_all: bool = True, load: bool = True
) -> Validation:
    """Every problem and note for the dataset at `root`; `decode_all=False` counts frames by packets,
    `load=False` skips loading it through LeRobot."""
    root = Path(root)
    result = Validation()
    if not (root / formats.INFO_PATH).is_file():
        result.problems.append(f"{root}: no {formats.INFO_PATH}: not a LeRobot dataset")
        return result
    info = json.loads((root / formats.INFO_PATH).read_text())
    if info.get("codebase_version") != formats.CODEBASE_VERSION:
        result.problems.append(
            f"{formats.INFO_PATH}: codebase_version {info.get('codebase_version')}, "
            f"expected {formats.CODEBASE_VERSION}"
        )
    features = info.get("features", {})
    version = schema_version_of(features)
    if version != SCHEMA_VERSION:
        made = f"feature schema {version}" if version is not None else "not this converter's features"
        result.problems.append(
            f"{made}; this lerobot-dvrk reads schema {SCHEMA_VERSION}: convert the raw trials again"
        )
        return result
    try:
        episodes = _read_table(sorted((root / "meta" / "episodes").glob("*/*.parquet")))
        data = _read_table(sorted((root / "data").glob("*/*.parquet")))
    except (OSError, pa.ArrowException, ValueError) as err:
        result.problems.append(f"the parquet files cannot be read: {err}")
        return result
    _check_features(features, result)
    _check_rows(data, episodes, info, result)
    trials = _check_trials(data, episodes, info, result)
    _check_videos(root, episodes, info, _frame_times if decode_all else _packet_times, result)
    _check_stats(root, features, result)
    _check_release_files(root, features, any(t != NOT_A_TRIAL for t in trials), result)
    if load and not result.problems:
        _check_loading(repo_id or f"local/{root.name}", root, features, result)
    return result


def _read_table(paths: list[Path]) -> dict[str, np.ndarray | list]:
    """The columns of parquet files read one after the other: numbers as arrays, vectors as (n, dim)."""
    if not paths:
        raise ValueError("no parquet files")
    table = pa.concat_tables([pq.read_table(p) for p in paths], promote_options="default")
    columns: dict = {}
    for name in table.column_names:
        column = table.column(name).combine_chunks()
        kind = column.type
        if pa.types.is_list(kind) or pa.types.is_large_list(kind) or pa.types.is_fixed_size_list(kind):
            inner = column.type.value_type
            # a column some rows lack (a merge with a dataset that has no such column) stays a list
            if (pa.types.is_floating(inner) or pa.types.is_integer(inner)) and column.null_count == 0:
                flat = column.flatten().to_numpy()
                columns[name] = flat.reshape(len(column), -1) if len(column) else flat.reshape(0, 0)
                continue
            columns[name] = column.to_pylist()
        else:
            columns[name] = column.to_numpy(zero_copy_only=False)
    return columns


def _vectors(data: dict, key: str, rows: slice) -> np.ndarray:
    return np.asarray(data[key][rows], dtype=np.float64).reshape(rows.stop - rows.start, -1)


def _check_features(features: dict, result: Validation) -> None:
    """The schema's features with their shapes and names; absent ones are notes (an edit removed them,
    or a recording made elsewhere lacks them)."""
    extra = features.get(TARGET_PIXELS_EXTRA, {}).get("shape", [2 * 3 + 1])[0]
    expected = dataset_features((extra - 1) // 2)
    for key, ft in features.items():
        if key in expected and (
            list(ft["shape"]) != list(expected[key]["shape"]) or ft.get("names") != expected[key]["names"]
        ):
            result.problems.append(
                f"{formats.INFO_PATH}: {key} has shape {ft['shape']} / names {ft.get('names')}"
            )
    missing = [key for key in expected if key not in features]
    cameras = [key for key in missing if key in IMAGE_KEYS]
    inputs = [key for key in missing if key in POLICY_INPUTS]
    others = [key for key in missing if key not in cameras and key not in inputs]
    if cameras:
        result.notes.append(
            f"no camera {', '.join(k.rsplit('.', 1)[1] for k in cameras)}: the policies train on the cameras "
            "there are (--policy.cameras)"
        )
    if inputs:
        result.notes.append(
            f"no {', '.join(inputs)}: the dvrk policies' defaults read them (docs/policies.md says which "
            "option turns each off); LeRobot's own policies train on what there is"
        )
    if others:
        result.notes.append(f"features not in this dataset: {', '.join(others)} (no policy reads them)")


def _check_rows(data: dict, episodes: dict, info: dict, result: Validation) -> None:
    problems = result.problems
    total = len(data["index"])
    if total != info.get("total_frames"):
        problems.append(f"data: {total} rows but info.json says total_frames={info.get('total_frames')}")
    if not np.array_equal(data["index"], np.arange(total)):
        problems.append("data: global index is not 0..total_frames-1 in order")
    if len(episodes["episode_index"]) != info.get("total_episodes"):
        problems.append(
            f"meta/episodes: {len(episodes['episode_index'])} episodes but info.json says "
            f"total_episodes={info.get('total_episodes')}"
        )
    fps = info["fps"]
    for e, episode in enumerate(episodes["episode_index"]):
        rows = slice(int(episodes["dataset_from_index"][e]), int(episodes["dataset_to_index"][e]))
        where = _episode_name(episodes, e, data)
        length = int(episodes["length"][e])
        if rows.stop - rows.start != length or not (data["episode_index"][rows] == episode).all():
            problems.append(f"{where}: rows {rows.start}:{rows.stop} do not hold its {length} frames")
            continue
        if not np.array_equal(data["frame_index"][rows], np.arange(length)):
            problems.append(f"{where}: frame_index is not 0..{length - 1}")
        timestamps = data["timestamp"][rows].astype(np.float64)
        if np.abs(timestamps - np.arange(length) / fps).max() > _TS_TOL:
            problems.append(f"{where}: timestamps are not frame_index / {fps}")
        for key in (k for k in (STATE, ACTION, SETPOINT, ARM1_POSE, ARM1_SETPOINT) if k in data):
            q = _vectors(data, key, rows)[:, 3:]
            if np.abs(np.linalg.norm(q, axis=1) - 1).max() > 1e-4:
                problems.append(f"{where}: {key} quaternions are not unit")
            if len(q) > 1 and (np.sum(q[1:] * q[:-1], axis=1) < 0).any():
                problems.append(f"{where}: {key} quaternion sign jumps")
        if SOURCE_TRIAL in data and data[SOURCE_TRIAL][rows.start] != NOT_A_TRIAL:
            _check_setpoints(data, rows, where, problems)


def _check_setpoints(data: dict, rows: slice, where: str, problems: list[str]) -> None:
    """In a release trial each setpoint is the previous frame's command (the measured pose at first)."""
    if SETPOINT_VALID in data:
        valid = np.asarray(data[SETPOINT_VALID][rows], dtype=np.float64).reshape(-1)
        if not np.array_equal(valid, (np.arange(len(valid)) > 0).astype(np.float64)):
            problems.append(f"{where}: {SETPOINT_VALID} is not 0 at the first frame and 1 after")
    for setpoint, pose, command in (
        (SETPOINT, STATE, ACTION),
        (ARM1_SETPOINT, ARM1_POSE, "command.arm1.pose"),
    ):
        if not all(k in data for k in (setpoint, pose, command)):
            continue
        values = _vectors(data, setpoint, rows)
        expected = np.concatenate([_vectors(data, pose, rows)[:1], _vectors(data, command, rows)[:-1]])
        position_ok = np.array_equal(values[:, :3], expected[:, :3])
        rotation_ok = np.allclose(np.abs(np.sum(values[:, 3:] * expected[:, 3:], axis=1)), 1.0, atol=1e-5)
        if not (position_ok and rotation_ok):
            problems.append(f"{where}: {setpoint} is not the previous frame's {command}")


def _episode_name(episodes: dict, e: int, data: dict) -> str:
    trial = _episode_trial(episodes, e, data)
    suffix = f" (trial {trial})" if trial not in (None, NOT_A_TRIAL) else ""
    return f"episode {int(episodes['episode_index'][e])}{suffix}"


def _episode_trial(episodes: dict, e: int, data: dict) -> int | None:
    if SOURCE_TRIAL in data:
        start = int(episodes["dataset_from_index"][e])
        if start < len(data[SOURCE_TRIAL]):
            return int(data[SOURCE_TRIAL][start])
    return int(episodes["trial"][e]) if "trial" in episodes else None


def _check_trials(data: dict, episodes: dict, info: dict, result: Validation) -> list[int]:
    """Each episode one trial throughout; the episode columns and info.json's splits, where present,
    agreeing with it, and notes for what an edit dropped or reset. Returns each episode's trial."""
    if SOURCE_TRIAL not in data:
        result.notes.append(f"no {SOURCE_TRIAL}: the episodes do not know their d-lfd trials")
        return []
    trials = []
    for e in range(len(episodes["episode_index"])):
        rows = slice(int(episodes["dataset_from_index"][e]), int(episodes["dataset_to_index"][e]))
        values = np.unique(data[SOURCE_TRIAL][rows])
        if len(values) != 1:
            result.problems.append(
                f"{_episode_name(episodes, e, data)}: {SOURCE_TRIAL} is not constant: {values}"
            )
            return
        trials.append(int(values[0]))
    release = [t for t in trials if t != NOT_A_TRIAL]
    if "trial" in episodes:
        # a merge with a dataset whose episodes have no such columns (a recording) leaves them empty there
        listed = [(e, t) for e, t in enumerate(episodes["trial"]) if t is not None and t == t]
        if any(int(t) != trials[e] for e, t in listed):
            result.problems.append(f"meta/episodes: the trial column disagrees with {SOURCE_TRIAL}")
        if len(listed) < len(trials):
            result.notes.append(
                f"meta/episodes: {len(trials) - len(listed)} episode(s) without a trial and split (merged "
                f"from a dataset without those columns): read from {SOURCE_TRIAL}"
            )
        splits = episodes.get("split")
        if splits is not None and any(
            splits[e] is not None and str(splits[e]) != _split(trials[e]) for e, _ in listed
        ):
            result.problems.append("meta/episodes: the split column is not the authors' split of the trials")
    elif release:
        result.notes.append(
            f"meta/episodes has no trial and split columns (LeRobot's dataset tools drop columns they do not "
            f"know): the trials are read from {SOURCE_TRIAL}, the split follows from them"
        )
    if release and len(release) == len(trials) and trials == sorted(trials):
        expected = authors_splits(trials)
        if info.get("splits") != expected:
            result.notes.append(
                f"info.json splits {info.get('splits')} are not the authors' split of these trials "
                f"{expected} (LeRobot's dataset tools reset them): lerobot-dvrk reads each episode's split "
                f"from {SOURCE_TRIAL}"
            )
    return trials


def _split(trial: int) -> str:
    return authors_split(trial) if trial != NOT_A_TRIAL else "recorded"


def _check_videos(
    root: Path, episodes: dict, info: dict, frame_times: Callable[[Path], np.ndarray], result: Validation
) -> None:
    """Count the frames of each episode of every video file by presentation time."""
    keys = [k for k, ft in info["features"].items() if ft["dtype"] == "video"]
    for key in progress(keys, "validate: videos", unit="camera"):
        files: dict[tuple[int, int], list[int]] = {}
        for e in range(len(episodes["episode_index"])):
            chunk, file = (
                int(episodes[f"videos/{key}/chunk_index"][e]),
                int(episodes[f"videos/{key}/file_index"][e]),
            )
            files.setdefault((chunk, file), []).append(e)
        for (chunk, file), eps in files.items():
            path = root / info["video_path"].format(video_key=key, chunk_index=chunk, file_index=file)
            try:
                times = frame_times(path)
            except (av.error.FFmpegError, FileNotFoundError, IndexError) as err:
                result.problems.append(f"{path.relative_to(root)}: cannot be decoded: {err}")
                continue
            for e in eps:
                start, end = (
                    episodes[f"videos/{key}/from_timestamp"][e],
                    episodes[f"videos/{key}/to_timestamp"][e],
                )
                n = int(np.sum((times >= start - 1e-3) & (times < end - 1e-3)))
                if n != int(episodes["length"][e]):
                    result.problems.append(
                        f"{path.relative_to(root)}: {_episode_name(episodes, e, {})} decodes to {n} frames, "
                        f"expected {int(episodes['length'][e])}"
                    )


def _frame_times(path: Path) -> np.ndarray:
    """Presentation times (s) of every decoded frame."""
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        return np.array([float(f.pts * f.time_base) for f in container.decode(stream)])


def _packet_times(path: Path) -> np.ndarray:
    """Presentation times (s) of the stream's packets, read without decoding (the flush packet has none)."""
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        pts = [packet.pts for packet in container.demux(stream) if packet.pts is not None]
        return np.sort(np.array(pts, dtype=np.float64) * float(stream.time_base))


def _check_stats(root: Path, features: dict, result: Validation) -> None:
    path = root / formats.STATS_PATH
    stats = json.loads(path.read_text()) if path.is_file() else {}
    for key, ft in features.items():
        if ft["dtype"] == "string" or key in formats.DEFAULT_FEATURES:
            continue
        s = stats.get(key)
        if not s or not all(k in s for k in ("mean", "std", "min", "max", "count")):
            result.problems.append(f"{formats.STATS_PATH}: no complete stats for {key}")
            continue
        if not all(
            np.isfinite(np.asarray(s[k], dtype=np.float64)).all() for k in ("mean", "std", "min", "max")
        ):
            result.problems.append(f"{formats.STATS_PATH}: non-finite stats for {key}")
        if ft["dtype"] == "video" and np.asarray(s["mean"]).shape != (3, 1, 1):
            result.problems.append(
                f"{formats.STATS_PATH}: image stats for {key} have shape {np.asarray(s['mean']).shape}, "
                "expected (3, 1, 1)"
            )


PROVENANCE_FILES = (CONVERSION_JSON, "meta/bags.json")
"""The converters' records of how a dataset was made: of the d-lfd release, of a lab's bags."""


def _check_release_files(root: Path, features: dict, has_release_trials: bool, result: Validation) -> None:
    """The converters' own files: their absence is a note saying what is lost and what remains."""
    calibration = root / CALIBRATION_JSON
    in_features = [k for k in RELEASE_ONLY if k.startswith("observation.calibration.") and k in features]
    if calibration.is_file():
        cameras = json.loads(calibration.read_text()).get("cameras", {})
        incomplete = [
            c
            for c in CAMERAS
            if c not in cameras or set(cameras[c].get("pose_in_base_mm", {})) != {"arm1", "arm2"}
        ]
        if incomplete:
            result.problems.append(f"{CALIBRATION_JSON}: no complete calibration for {incomplete}")
    elif has_release_trials and len(in_features) == 3:
        result.notes.append(
            f"no {CALIBRATION_JSON}: the calibration is still in the observation.calibration.* features "
            "(lerobot_dvrk_conversion.calibration.dataset_calibration rebuilds the file's content from them)"
        )
    elif has_release_trials:
        result.notes.append(
            f"no {CALIBRATION_JSON} and not all observation.calibration.* features: calibration lost"
        )
    if not any((root / name).is_file() for name in PROVENANCE_FILES):
        result.notes.append(
            f"no {' or '.join(PROVENANCE_FILES)}: how the dataset was made (converter version, source, "
            "codec, and for the release its video start offsets and skipped trials) is not recorded; "
            "the data does not depend on it"
        )
    if not (root / "README.md").is_file():
        result.notes.append("no dataset card (README.md): `lerobot-dvrk push` uploads LeRobot's generic one")


def _check_loading(repo_id: str, root: Path, features: dict, result: Validation) -> None:
    """LeRobot's own loader, with a delta_timestamps window (a superset of the plain path)."""
    from lerobot_dvrk.core.lerobot_compat.datasets import LeRobotDataset

    fps = json.loads((root / formats.INFO_PATH).read_text())["fps"]
    window = {STATE: [-2 / fps, -1 / fps, 0.0], ACTION: [-1 / fps, 0.0]}
    cameras = [k for k in IMAGE_KEYS if k in features]
    if cameras:
        window[cameras[0]] = [-1 / fps, 0.0]
    try:
        dataset = LeRobotDataset(repo_id, root=root, delta_timestamps=window)
        for index in (0, len(dataset) - 1):
            item = dataset[index]
            for key in cameras:
                shape = tuple(item[key].shape[-3:])
                if shape != (3, *features[key]["shape"][:2]):
                    result.problems.append(f"LeRobotDataset item {index}: {key} has shape {shape}")
            if tuple(item[STATE].shape) != (3, 7):
                result.problems.append(
                    f"a delta_timestamps window gives {STATE} shape {tuple(item[STATE].shape)}, "
                    "expected (3, 7)"
                )
    except Exception as err:  # report, do not crash: this is the validator
        result.problems.append(f"LeRobotDataset cannot load {root}: {type(err).__name__}: {err}")
