"""`lerobot-dvrk convert`: raw release -> LeRobot v3.0 dataset, every camera of every trial in parallel.

Two passes. First every selected trial's raw inputs are read and checked (robot log, video headers and
frame counts, start offset; in parallel, no frame decoded); every bad trial is reported at once before
anything is encoded. The checked trials also decide the dataset-wide layout (how many rows of field g to
keep). Then the dataset writer encodes each camera of each trial in a worker pool, while this process
reads the release's calibration (which only the vectors need), and assembles the dataset.

Nothing here imports torch or LeRobot's dataset classes (dataset_writer says why), so a bad trial is
answered, and a good one starts encoding, within the first seconds.

Everything is built in a work folder beside the output (`.<name>.work/`); the output path only ever
changes by one atomic rename of a complete, validated dataset. Finished videos survive a crash or a
failure of another trial, and `--resume` reuses those whose inputs and settings still match.
"""

from __future__ import annotations

import os
import shutil
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

from lerobot_dvrk import __version__
from lerobot_dvrk.core.lerobot_compat.formats import encoder_options
from lerobot_dvrk.core.progress import progress
from lerobot_dvrk.core.schema import CAMERAS, SCHEMA_VERSION, dataset_features, extra_target_rows_for
from lerobot_dvrk_conversion.calibration import check_calibration_files, read_calibration
from lerobot_dvrk_conversion.card import write_card
from lerobot_dvrk_conversion.dataset_writer import DatasetSpec, Encoding, EncodingFailed, write_dataset
from lerobot_dvrk_conversion.episode import RawTrial, inspect_trial, synced_episode, trial_videos
from lerobot_dvrk_conversion.errors import BadTrialsError, RawDataError
from lerobot_dvrk_conversion.metadata import authors_splits, write_release_metadata
from lerobot_dvrk_conversion.raw_layout import (
    TrialFiles,
    list_trials,
    read_dataset_size,
    read_provenance,
    read_start_offsets,
)
from lerobot_dvrk_conversion.validate import validate_dataset


@dataclass
class ConversionReport:
    root: Path
    trials: list[int] = field(default_factory=list)
    skipped: dict[int, str] = field(default_factory=dict)
    """Trial -> why it was skipped (`--skip-bad`), its file named relative to the raw folder."""
    reused: list[int] = field(default_factory=list)
    """Trials whose every video an interrupted run had finished (`--resume`)."""
    frames: int = 0
    seconds: float = 0.0


@dataclass(frozen=True)
class Release:
    """The release-level inputs every trial needs, read once before any trial."""

    raw_dir: Path
    offsets: dict[int, float]
    sizes: dict[int, int]
    provenance: dict

    def files(self, trial: int) -> TrialFiles:
        return TrialFiles(trial, self.raw_dir / str(trial))


def convert_release(
    raw_dir: Path | str,
    repo_id: str,
    root: Path | str,
    trials: list[int] | None = None,
    workers: int | None = None,
    vcodec: str = "libsvtav1",
    overwrite: bool = False,
    skip_bad: bool = False,
    resume: bool = False,
    start_offsets: dict[int, float] | None = None,
    offsets_file: Path | None = None,
) -> ConversionReport:
    """Convert `trials` (default: every trial folder) of `raw_dir` into a dataset at `root`.

    Raises BadTrialsError listing every bad trial (unless `skip_bad`), RawDataError for bad
    release-level input, FileExistsError for an existing output without `overwrite`, ValueError for
    a codec LeRobot does not offer.
    """
    started = time.monotonic()
    raw_dir, root = Path(raw_dir).resolve(), Path(root).resolve()
    _check_paths(raw_dir, root, overwrite)
    encoder_options(vcodec)  # an unknown codec fails here, not in every worker
    wanted = _wanted_trials(raw_dir, trials)
    release = Release(
        raw_dir=raw_dir,
        offsets={**read_start_offsets(raw_dir, offsets_file), **(start_offsets or {})},
        sizes=read_dataset_size(raw_dir),
        provenance=read_provenance(raw_dir),
    )
    workers = max(1, min(workers or os.cpu_count() or 1, len(wanted) * len(CAMERAS)))
    check_calibration_files(raw_dir)  # their content is read while the videos encode
    inspected, bad = _inspect(release, wanted, workers)
    if bad and not skip_bad:
        raise BadTrialsError(
            raw_dir, bad, "nothing was encoded; fix them, or pass --skip-bad to convert the rest"
        )
    if not inspected:
        raise BadTrialsError(raw_dir, bad, "every selected trial is bad")
    extra_target_rows = extra_target_rows_for(max(raw.log.max_extra_target_rows for raw in inspected))

    work = root.with_name(f".{root.name}.work")
    if work.exists() and not resume:
        shutil.rmtree(work)
    report = ConversionReport(root=root, skipped={t: e.relative_to(raw_dir) for t, e in bad.items()})
    report.trials = [raw.trial for raw in inspected]
    fingerprints = [_fingerprint(release.files(raw.trial), raw, extra_target_rows) for raw in inspected]
    spec = DatasetSpec(
        repo_id, dataset_features(extra_target_rows), vcodec=vcodec, splits=authors_splits(report.trials)
    )

    def finish(built: Path) -> None:
        offsets = {str(raw.trial): raw.start_offset_s for raw in inspected}
        write_release_metadata(
            built, calibration, report, release.provenance, vcodec, __version__, offsets, extra_target_rows
        )
        write_card(built, repo_id)

    encoding = Encoding(
        [trial_videos(raw, fp) for raw, fp in zip(inspected, fingerprints, strict=True)], spec, work, workers
    )
    try:
        calibration = read_calibration(raw_dir)
    except BaseException:
        encoding.abort()  # a release-level error: no trial converts without the calibration
        shutil.rmtree(work, ignore_errors=True)
        raise
    episodes = [
        synced_episode(raw, calibration, extra_target_rows, fp)
        for raw, fp in zip(inspected, fingerprints, strict=True)
    ]
    try:
        written = write_dataset(
            episodes,
            spec,
            root,
            work,
            workers,
            overwrite,
            finish,
            # Packets, not a full decode: the encoder has just written these files and counted their frames.
            validate=lambda built: validate_dataset(built, repo_id, decode_all=False, load=False).problems,
            encoding=encoding,
        )
    except EncodingFailed as failed:
        kept = len(episodes) - len(failed.report.failed)
        errors = {inspected[i].trial: error for i, error in failed.report.failed.items()}
        raise BadTrialsError(
            raw_dir,
            errors,
            f"found while encoding; the {kept} other trial(s) are kept in {work}: fix the input and "
            "run again with --resume to reuse them",
        ) from None
    report.reused = [report.trials[i] for i in written.reused_episodes]
    report.frames = written.frames
    shutil.rmtree(work)
    report.seconds = time.monotonic() - started
    return report


def _wanted_trials(raw_dir: Path, trials: list[int] | None) -> list[int]:
    available = list_trials(raw_dir)
    wanted = available if trials is None else sorted(set(trials))
    missing = sorted(set(wanted) - set(available))
    if missing:
        raise RawDataError(missing[0], raw_dir / str(missing[0]), f"trial folder(s) {missing} not found")
    if not wanted:
        raise RawDataError(None, raw_dir, "no trial folders (named by trial number) found")
    return wanted


def _inspect_trial(release: Release, trial: int) -> RawTrial:
    files = release.files(trial)
    return inspect_trial(files, release.offsets.get(trial), release.sizes.get(trial) or None)


def _inspect(
    release: Release, trials: list[int], workers: int
) -> tuple[list[RawTrial], dict[int, RawDataError]]:
    """Every trial's raw inputs checked (no frame decoded), in parallel: the good ones in trial order, and
    the bad."""
    results: dict[int, RawTrial | RawDataError] = {}
    with progress(desc="checking trials", total=len(trials), unit="trial") as bar:
        if workers == 1 or len(trials) == 1:
            for trial in trials:
                results[trial] = _checked(release, trial)
                bar.update(1)
        else:
            with ProcessPoolExecutor(max_workers=min(workers, len(trials))) as pool:
                futures = {pool.submit(_checked, release, trial): trial for trial in trials}
                for future in as_completed(futures):
                    results[futures[future]] = future.result()
                    bar.update(1)
    good = [results[t] for t in trials if isinstance(results[t], RawTrial)]
    bad = {t: r for t, r in results.items() if isinstance(r, RawDataError)}
    return good, bad


def _checked(release: Release, trial: int) -> RawTrial | RawDataError:
    try:
        return _inspect_trial(release, trial)
    except RawDataError as err:
        return err


def _check_paths(raw_dir: Path, root: Path, overwrite: bool) -> None:
    if root == raw_dir or root.is_relative_to(raw_dir):
        raise RawDataError(None, root, f"output path is inside the input {raw_dir}: choose another --root")
    if raw_dir.is_relative_to(root):
        raise RawDataError(None, root, f"output path contains the input {raw_dir}")
    if root.exists() and not overwrite:
        raise FileExistsError(
            f"{root} already exists: pass --overwrite to replace it (or choose another --root)"
        )


def _fingerprint(files: TrialFiles, raw: RawTrial, extra_target_rows: int) -> dict:
    """What a trial's videos are made from: --resume reuses a finished video only if all of it matches."""
    sources = [files.data_mat] + [files.video(c) for c in CAMERAS]
    return {
        "version": __version__,
        "schema_version": SCHEMA_VERSION,
        "extra_target_rows": extra_target_rows,
        "start_offset_s": raw.start_offset_s,
        "sources": {p.name: [p.stat().st_size, p.stat().st_mtime_ns] for p in sources},
    }
