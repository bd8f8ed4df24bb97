"""Synced episodes -> a LeRobot v3.0 dataset, written with numpy, pyarrow and PyAV alone.

Every camera of every episode is encoded in a worker pool into a file of its own (`encode`), then the
dataset is assembled in LeRobot's layout (lerobot_compat.formats): the episodes' rows in data parquet
files (a row group per episode), each camera's episode files joined into its video files, meta/episodes
with every episode's location and stats, meta/stats.json, meta/tasks.parquet and meta/info.json, files
rotated at LeRobot's sizes. The result is what LeRobot's own recording and aggregation write
(tests/conversion/test_dataset_writer.py loads it with the installed LeRobot and compares), minus their
cost: neither torch nor LeRobot's dataset classes are imported, which is what lets a short conversion
start encoding in its first second.

Everything happens in a work folder; the caller's `finish` adds its own files (provenance, card), the
result is validated, and only then renamed to the output path.
"""

from __future__ import annotations

import json
import multiprocessing
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from lerobot_dvrk.core.lerobot_compat import formats
from lerobot_dvrk.core.progress import progress
from lerobot_dvrk.core.schema import FPS, ROBOT_TYPE, TASK, image_key
from lerobot_dvrk_conversion.atomic import move_into_place
from lerobot_dvrk_conversion.encode import CameraJob, encode_camera
from lerobot_dvrk_conversion.episode_source import EpisodeSource, EpisodeVideos
from lerobot_dvrk_conversion.errors import InputError
from lerobot_dvrk_conversion.stats import aggregate, to_json, vector_stats
from lerobot_dvrk_conversion.video_io import concatenate, probe_video

MB = 1024 * 1024


@dataclass(frozen=True)
class DatasetSpec:
    """What every episode of the dataset shares."""

    repo_id: str
    features: dict[str, dict]
    """The dataset's own features (schema.dataset_features or a subset), without LeRobot's defaults."""
    vcodec: str = "libsvtav1"
    fps: int = FPS
    robot_type: str = ROBOT_TYPE
    task: str = TASK
    splits: dict[str, str] | None = None
    """LeRobot's `splits` (name -> "first:end" episode range); None: every episode in "train"."""

    @property
    def video_keys(self) -> list[str]:
        return [key for key, ft in self.features.items() if ft["dtype"] == "video"]


@dataclass
class WriteReport:
    """What `write_dataset` did: episodes encoded now or reused from an earlier run."""

    episodes: int = 0
    frames: int = 0
    reused_episodes: list[int] = field(default_factory=list)
    """Episodes whose every video an earlier run had finished."""
    failed: dict[int, InputError] = field(default_factory=dict)
    """Episode index -> the input error that stopped its encoding (nothing was assembled then)."""


class EncodingFailed(Exception):
    """Some episodes' inputs failed while being encoded; the finished ones are kept for a resume."""

    def __init__(self, report: WriteReport, work: Path):
        self.report = report
        self.work = work
        super().__init__(
            f"{len(report.failed)} episode(s) failed while encoding; finished ones kept in {work}"
        )


class Encoding:
    """Every camera of every episode being encoded by a pool of worker processes, from construction on,
    so that the caller can do other work (read what only assembly needs) meanwhile. Videos finished by
    an earlier run with the same fingerprints are reused. `wait` collects the results."""

    def __init__(self, episodes: list[EpisodeVideos], spec: DatasetSpec, work: Path, workers: int):
        self.jobs = [_camera_jobs(i, episode, spec, work) for i, episode in enumerate(episodes)]
        self.names = [episode.name for episode in episodes]
        done = [{key: job.is_done() for key, job in cameras.items()} for cameras in self.jobs]
        self.reused_episodes = [i for i, flags in enumerate(done) if all(flags.values())]
        # Longest first, so that the pool does not end on one long job with the other workers idle.
        self._todo = sorted(
            (
                (i, job)
                for i, cameras in enumerate(self.jobs)
                for key, job in cameras.items()
                if not done[i][key]
            ),
            key=lambda item: -item[1].source.num_frames,
        )
        workers = min(workers, len(self._todo))
        self._pool = multiprocessing.Pool(workers) if workers > 1 else None
        self._results = (
            self._pool.imap_unordered(_attempt, self._todo)
            if self._pool is not None
            else (_attempt(item) for item in self._todo)
        )

    def wait(self) -> dict[int, InputError]:
        """Wait for every job; the input errors that stopped an episode, by episode index. Any other
        error stops the pool and propagates."""
        failed: dict[int, InputError] = {}
        try:
            with progress(desc="encoding videos", total=len(self._todo), unit="video") as bar:
                for episode, error in self._results:
                    if error is not None:
                        failed.setdefault(episode, error)
                    bar.update(1)
        except BaseException:
            self.abort()
            raise
        if self._pool is not None:
            self._pool.close()
            self._pool.join()
        return failed

    def abort(self) -> None:
        """Stop the workers now (what they were encoding is left as partial files, never used)."""
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()


def write_dataset(
    episodes: list[EpisodeSource],
    spec: DatasetSpec,
    root: Path,
    work: Path,
    workers: int,
    overwrite: bool = False,
    finish: Callable[[Path], None] | None = None,
    validate: Callable[[Path], list[str]] | None = None,
    encoding: Encoding | None = None,
) -> WriteReport:
    """Encode (or wait for `encoding`, started earlier on these episodes), assemble, `finish`, `validate`
    (a list of problems; any fails the write) and move the dataset into place at `root`. Raises
    EncodingFailed when some episodes' inputs fail while encoding."""
    encoding = encoding or Encoding([episode.videos for episode in episodes], spec, work, workers)
    if encoding.names != [episode.name for episode in episodes]:
        raise ValueError("the encoding was started on other episodes")
    report = WriteReport(episodes=len(episodes), frames=sum(e.num_frames for e in episodes))
    report.reused_episodes = encoding.reused_episodes
    report.failed = encoding.wait()
    if report.failed:
        raise EncodingFailed(report, work)
    built = work / "dataset"
    shutil.rmtree(built, ignore_errors=True)
    assemble(episodes, encoding.jobs, spec, built)
    if finish is not None:
        finish(built)
    problems = validate(built) if validate is not None else []
    if problems:
        raise RuntimeError(f"the dataset built for {root} failed validation:\n  " + "\n  ".join(problems))
    move_into_place(built, root, overwrite)
    return report


def _camera_jobs(index: int, episode: EpisodeVideos, spec: DatasetSpec, work: Path) -> dict[str, CameraJob]:
    folder = work / "episodes" / f"{index:06d}"
    cameras = {image_key(c): c for c in episode.cameras}
    missing = sorted(set(spec.video_keys) - set(cameras))
    if missing:
        raise ValueError(f"{episode.name}: no frames for {missing}")
    return {
        key: CameraJob(
            episode.cameras[cameras[key]],
            folder / f"{cameras[key]}.mp4",
            spec.vcodec,
            spec.fps,
            {
                **episode.fingerprint,
                "episode": episode.name,
                "camera": cameras[key],
                "vcodec": spec.vcodec,
                "fps": spec.fps,
            },
        )
        for key in spec.video_keys
    }


def _attempt(item: tuple[int, CameraJob]) -> tuple[int, InputError | None]:
    """Run one job (in a worker): its episode, and the input error that stopped it if one did."""
    episode, job = item
    try:
        encode_camera(job)
    except InputError as error:
        return episode, error
    return episode, None


# --- assembly: LeRobot's v3.0 layout from the encoded episodes -------------------------------------


def assemble(
    episodes: list[EpisodeSource], jobs: list[dict[str, CameraJob]], spec: DatasetSpec, root: Path
) -> None:
    """Write the dataset at `root` (a new folder) from the episodes and their encoded videos."""
    root.mkdir(parents=True)
    features = {**spec.features, **formats.DEFAULT_FEATURES}
    rows = [
        {"episode_index": i, "tasks": [spec.task], "length": e.num_frames} for i, e in enumerate(episodes)
    ]
    codec = _write_videos(jobs, spec, root, rows)
    columns = _write_data(episodes, spec, features, root, rows)
    for i, (row, episode, values) in enumerate(zip(rows, episodes, columns, strict=True)):
        row.update(episode.columns)
        stats = {key: vector_stats(values[key]) for key in features if key in values}
        stats.update({key: job.stats() for key, job in jobs[i].items()})
        row["stats"] = {key: stats[key] for key in features if key in stats}
    _write_episodes(rows, root)
    _write_json(root / formats.STATS_PATH, to_json(aggregate([row.pop("stats") for row in rows])))
    _write_tasks(root, spec.task)
    _write_json(root / formats.INFO_PATH, _info(spec, features, rows, codec))


def _write_videos(jobs: list[dict[str, CameraJob]], spec: DatasetSpec, root: Path, rows: list[dict]) -> str:
    """Each camera's episodes joined into its files, a new file once the next episode would take the
    current one to LeRobot's size limit; every episode's chunk, file and time span in it. Returns the
    codec name the container gives the streams."""
    codec = ""
    for key in progress(spec.video_keys, "joining videos", unit="camera"):
        groups: list[list[int]] = []
        size = 0.0
        for i, cameras in enumerate(jobs):
            episode_size = cameras[key].video.stat().st_size / MB
            if not groups or size + episode_size >= formats.VIDEO_FILES_SIZE_IN_MB:
                groups.append([])
                size = 0.0
            groups[-1].append(i)
            size += episode_size
        for number, group in enumerate(groups):
            chunk, file = divmod(number, formats.CHUNKS_SIZE)
            path = root / formats.VIDEO_PATH.format(video_key=key, chunk_index=chunk, file_index=file)
            path.parent.mkdir(parents=True, exist_ok=True)
            concatenate([jobs[i][key].video for i in group], path)
            codec = probe_video(path).codec
            offset = 0
            for i in group:
                rows[i].update(
                    {
                        f"videos/{key}/chunk_index": chunk,
                        f"videos/{key}/file_index": file,
                        f"videos/{key}/from_timestamp": offset / spec.fps,
                        f"videos/{key}/to_timestamp": (offset + rows[i]["length"]) / spec.fps,
                    }
                )
                offset += rows[i]["length"]
    return codec


def _write_data(
    episodes: list[EpisodeSource], spec: DatasetSpec, features: dict[str, dict], root: Path, rows: list[dict]
) -> list[dict[str, np.ndarray]]:
    """Every episode's rows, in episode order, a row group each; a new file once the next episode would
    take the current one to LeRobot's size limit. Returns each episode's columns."""
    columns, tables = [], []
    start = 0
    for i, episode in enumerate(episodes):
        columns.append(_episode_columns(episode, spec, i, start))
        tables.append(_table(columns[-1], features))
        rows[i].update({"dataset_from_index": start, "dataset_to_index": start + episode.num_frames})
        start += episode.num_frames
    groups: list[list[int]] = []
    size = 0.0
    for i, table in enumerate(tables):
        if not groups or size + table.nbytes / MB >= formats.DATA_FILES_SIZE_IN_MB:
            groups.append([])
            size = 0.0
        groups[-1].append(i)
        size += table.nbytes / MB
    for number, group in enumerate(groups):
        chunk, file = divmod(number, formats.CHUNKS_SIZE)
        path = root / formats.DATA_PATH.format(chunk_index=chunk, file_index=file)
        path.parent.mkdir(parents=True, exist_ok=True)
        with pq.ParquetWriter(path, tables[group[0]].schema, compression="snappy") as writer:
            for i in group:
                writer.write_table(tables[i])
                rows[i].update({"data/chunk_index": chunk, "data/file_index": file})
    return columns


def _episode_columns(
    episode: EpisodeSource, spec: DatasetSpec, index: int, start: int
) -> dict[str, np.ndarray]:
    """One episode's columns: its vector features in the dataset's order, then LeRobot's own (the
    timestamps as float64 frame_index / fps, what LeRobot computes their stats from)."""
    n = episode.num_frames
    columns: dict[str, np.ndarray] = {}
    for key, ft in spec.features.items():
        if ft["dtype"] == "video":
            continue
        values = np.asarray(episode.vectors[key], dtype=ft["dtype"]).reshape(n, -1)
        if values.shape != (n, ft["shape"][0]):
            raise ValueError(
                f"{episode.name}: {key} has shape {values.shape}, expected {(n, ft['shape'][0])}"
            )
        columns[key] = values
    frame = np.arange(n)
    columns["timestamp"] = frame / spec.fps
    columns["frame_index"] = frame
    columns["episode_index"] = np.full(n, index)
    columns["index"] = start + frame
    columns["task_index"] = np.zeros(n, dtype=np.int64)
    return columns


def _table(columns: dict[str, np.ndarray], features: dict[str, dict]) -> pa.Table:
    """The columns as LeRobot stores them: a vector as a list column, a one-dimensional feature as plain
    numbers, each in its feature's dtype."""
    arrays = {}
    for key, values in columns.items():
        values = values.astype(features[key]["dtype"]).reshape(len(values), -1)
        arrays[key] = _arrow_column(values)
    return pa.table(arrays)


def _arrow_column(values: np.ndarray) -> pa.Array:
    if values.shape[1] == 1:
        return pa.array(values[:, 0])
    flat = pa.array(values.reshape(-1))
    return pa.ListArray.from_arrays(
        pa.array(np.arange(0, values.size + 1, values.shape[1], dtype=np.int32)), flat
    )


def _write_episodes(rows: list[dict], root: Path) -> None:
    """meta/episodes, LeRobot's columns in its order; the stats flattened to `stats/<feature>/<name>`."""
    ordered = []
    for row in rows:
        videos = {k: v for k, v in row.items() if k.startswith("videos/")}
        head = ("episode_index", "tasks", "length")
        tail = ("dataset_from_index", "dataset_to_index", "stats")
        own = {
            k: v for k, v in row.items() if k not in (*head, *tail) and not k.startswith(("videos/", "data/"))
        }
        stats = {
            f"stats/{key}/{name}": value for key, ft in row["stats"].items() for name, value in ft.items()
        }
        ordered.append(
            {
                **{k: row[k] for k in head},
                **videos,
                "data/chunk_index": row["data/chunk_index"],
                "data/file_index": row["data/file_index"],
                **own,
                **stats,
                "dataset_from_index": row["dataset_from_index"],
                "dataset_to_index": row["dataset_to_index"],
                "meta/episodes/chunk_index": 0,
                "meta/episodes/file_index": 0,
            }
        )
    columns = {key: [_plain(row[key]) for row in ordered] for key in ordered[0]}
    path = root / formats.EPISODES_PATH.format(chunk_index=0, file_index=0)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.table(columns), path, compression="snappy")


def _plain(value):
    """Arrays as (nested) lists, the form pyarrow infers LeRobot's column types from."""
    return value.tolist() if isinstance(value, np.ndarray) else value


def _write_tasks(root: Path, task: str) -> None:
    """meta/tasks.parquet: the task strings as the index (named "task") of a task_index column, with
    the pandas metadata that makes `pandas.read_parquet` give them back so."""
    table = pa.table({"task_index": pa.array([0], pa.int64()), "task": pa.array([task], pa.large_string())})
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [
            {
                "name": None,
                "field_name": None,
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": {"encoding": "UTF-8"},
            }
        ],
        "columns": [
            {
                "name": "task_index",
                "field_name": "task_index",
                "pandas_type": "int64",
                "numpy_type": "int64",
                "metadata": None,
            },
            {
                "name": "task",
                "field_name": "task",
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": None,
            },
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }
    table = table.replace_schema_metadata({"pandas": json.dumps(pandas_meta)})
    pq.write_table(table, root / formats.TASKS_PATH, compression="snappy")


def _info(spec: DatasetSpec, features: dict[str, dict], rows: list[dict], codec: str) -> dict:
    """meta/info.json."""
    described = {}
    for key, ft in features.items():
        entry = {"dtype": ft["dtype"], "shape": list(ft["shape"]), "names": ft["names"]}
        if ft["dtype"] == "video":
            height, width, _ = ft["shape"]
            entry["info"] = formats.video_feature_info(codec, spec.vcodec, height, width, spec.fps)
        described[key] = entry
    episodes = len(rows)
    return {
        "codebase_version": formats.CODEBASE_VERSION,
        "fps": spec.fps,
        "total_episodes": episodes,
        "total_frames": sum(row["length"] for row in rows),
        "total_tasks": 1,
        "chunks_size": formats.CHUNKS_SIZE,
        "data_files_size_in_mb": formats.DATA_FILES_SIZE_IN_MB,
        "video_files_size_in_mb": formats.VIDEO_FILES_SIZE_IN_MB,
        "data_path": formats.DATA_PATH,
        "video_path": formats.VIDEO_PATH if spec.video_keys else None,
        "robot_type": spec.robot_type,
        "splits": spec.splits or {"train": f"0:{episodes}"},
        "features": described,
    }


def _write_json(path: Path, value: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(value, indent=4))
