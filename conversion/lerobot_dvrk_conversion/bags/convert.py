"""`lerobot-dvrk convert-bags`: a folder of dVRK bags -> one LeRobot v3.0 dataset, one episode per bag.

Three passes, the first two in parallel over the bags and before anything is encoded: every bag's
topics are listed (`survey`) and the dataset's streams decided from all of them; every bag is then read
and checked in full (`inspection`: types, stamps, values, frame sizes, the timeline, the vectors). Every
bad bag is reported at once, each with its topic and problem. Then the dataset writer encodes each
camera of each bag in a worker pool (the worker reads the bag itself) and assembles the dataset, with
this converter's record (`meta/bags.json`) and card beside LeRobot's files.

Everything is built in a work folder beside the output (`.<name>.work/`); the output path only ever
changes by one atomic rename of a complete, validated dataset. Finished videos survive a crash or a
failure of another bag, and `--resume` reuses those whose bag and settings still match.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

from lerobot_dvrk import __version__
from lerobot_dvrk.core.lerobot_compat.formats import encoder_options
from lerobot_dvrk.core.progress import progress
from lerobot_dvrk.core.schema import FPS, SCHEMA_VERSION
from lerobot_dvrk_conversion.bags.card import write_bag_card
from lerobot_dvrk_conversion.bags.discover import bag_name, find_bags
from lerobot_dvrk_conversion.bags.errors import BadBagsError, BagError
from lerobot_dvrk_conversion.bags.features import DatasetStreams, bag_features
from lerobot_dvrk_conversion.bags.inspection import InspectedBag, episode_source, inspect_bag
from lerobot_dvrk_conversion.bags.settings import BagSettings
from lerobot_dvrk_conversion.bags.survey import decide_streams, survey_bag
from lerobot_dvrk_conversion.dataset_writer import DatasetSpec, EncodingFailed, write_dataset
from lerobot_dvrk_conversion.errors import InputError
from lerobot_dvrk_conversion.validate import validate_dataset

BAGS_JSON = "meta/bags.json"


class BagSettingsError(ValueError):
    """Settings that contradict the bags (a reference camera none of them records)."""


@dataclass
class BagConversionReport:
    root: Path
    bags: list[str] = field(default_factory=list)
    """The converted bags, named relative to the folder of bags, in episode order."""
    skipped: dict[str, str] = field(default_factory=dict)
    """Bag -> why it was skipped (`--skip-bad`)."""
    reused: list[str] = field(default_factory=list)
    """Bags whose every video an interrupted run had finished (`--resume`)."""
    streams: DatasetStreams | None = None
    frames: int = 0
    seconds: float = 0.0


@dataclass(frozen=True)
class CheckedBags:
    """The outcome of the two checking passes: the good bags' episodes and every bad bag's error."""

    folder: Path
    streams: DatasetStreams
    inspected: list[InspectedBag]
    bad: list[BagError]


def convert_bags(
    bags_dir: Path | str,
    repo_id: str,
    root: Path | str,
    settings: BagSettings | None = None,
    workers: int | None = None,
    vcodec: str = "libsvtav1",
    overwrite: bool = False,
    skip_bad: bool = False,
    resume: bool = False,
) -> BagConversionReport:
    """Convert every bag under `bags_dir` into a dataset at `root`.

    Raises BadBagsError listing every bad bag (unless `skip_bad`), FileExistsError for an existing
    output without `overwrite`, ValueError for a codec LeRobot does not offer, BagSettingsError.
    """
    started = time.monotonic()
    settings = settings or BagSettings()
    check_rate(settings)
    folder, root = Path(bags_dir).resolve(), Path(root).resolve()
    check_output_path(folder, root, overwrite)
    encoder_options(vcodec)  # an unknown codec fails here, not in every worker
    workers = max(1, workers or os.cpu_count() or 1)
    checked = check_bags(folder, settings, workers)
    if checked.bad and not skip_bad:
        raise BadBagsError(
            folder, checked.bad, "nothing was encoded; fix them, or pass --skip-bad to convert the rest"
        )
    if not checked.inspected:
        raise BadBagsError(folder, checked.bad, "every bag is bad")
    report = BagConversionReport(
        root=root,
        bags=[bag.name for bag in checked.inspected],
        skipped={bag_name(Path(e.bag), folder): e.reason for e in checked.bad},
        streams=checked.streams,
    )
    work = root.with_name(f".{root.name}.work")
    if work.exists() and not resume:
        shutil.rmtree(work)
    written = write_bag_dataset(checked, settings, repo_id, root, work, workers, vcodec, overwrite, report)
    report.reused = [report.bags[i] for i in written.reused_episodes]
    report.frames = written.frames
    shutil.rmtree(work, ignore_errors=True)
    report.seconds = time.monotonic() - started
    return report


@dataclass(frozen=True)
class SurveyedBags:
    """The first checking pass: every bag's topics, and the streams the dataset records."""

    folder: Path
    bags: list[Path]
    """Every bag found, in path order."""
    found: dict[Path, dict[str, str]]
    """Each readable bag -> stream -> the topic it records the stream on."""
    streams: DatasetStreams
    bad: dict[Path, BagError]
    """Bags that cannot be read or lack a stream of the dataset."""

    @property
    def good(self) -> list[Path]:
        return [bag for bag in self.bags if bag in self.found and bag not in self.bad]


def survey_bags(folder: Path, settings: BagSettings, workers: int) -> SurveyedBags:
    """List the topics of every bag under `folder` and decide the dataset's streams from them."""
    bags = find_bags(folder)
    if not bags:
        raise InputError(f"{folder}: no bags (.bag files, ROS 2 bag folders, .db3 or .mcap files) found")
    calls = [(bag, settings.topics, settings.types) for bag in bags]
    surveyed = over_bags(survey_bag, calls, workers, "listing topics")
    found = {bag: result for bag, result in surveyed.items() if not isinstance(result, BagError)}
    bad = {bag: result for bag, result in surveyed.items() if isinstance(result, BagError)}
    streams, lacking = decide_streams(found, settings.topics)
    bad.update(lacking)
    if settings.reference_camera is not None and settings.reference_camera not in streams.cameras:
        raise BagSettingsError(
            f"--reference-camera {settings.reference_camera}: no bag records that camera "
            f"(the bags record {', '.join(streams.cameras) or 'no camera'})"
        )
    return SurveyedBags(folder, bags, found, streams, bad)


def check_bags(folder: Path, settings: BagSettings, workers: int) -> CheckedBags:
    """Both checking passes over every bag under `folder`: what the dataset records, and each bag read
    in full against it. Nothing is encoded."""
    surveyed = survey_bags(folder, settings, workers)
    good = surveyed.good
    calls = [(bag, folder, surveyed.found[bag], surveyed.streams, settings) for bag in good]
    inspected = over_bags(inspect_bag, calls, workers, "checking bags")
    bad = {**surveyed.bad, **{bag: r for bag, r in inspected.items() if isinstance(r, BagError)}}
    return CheckedBags(
        folder=folder,
        streams=surveyed.streams,
        inspected=[inspected[bag] for bag in good if not isinstance(inspected[bag], BagError)],
        bad=[bad[bag] for bag in surveyed.bags if bag in bad],
    )


def write_bag_dataset(
    checked: CheckedBags,
    settings: BagSettings,
    repo_id: str,
    root: Path,
    work: Path,
    workers: int,
    vcodec: str,
    overwrite: bool,
    report: BagConversionReport,
):
    """The checked bags encoded and assembled by the dataset writer into a validated dataset at `root`."""
    episodes = [episode_source(bag, settings, checked.streams) for bag in checked.inspected]
    spec = DatasetSpec(repo_id, bag_features(checked.streams), vcodec=vcodec, fps=settings.fps)

    def finish(built: Path) -> None:
        episodes = [(bag.name, bag.record) for bag in checked.inspected]
        record = bags_record(checked.folder, checked.streams, episodes, settings, vcodec, report.skipped)
        (built / BAGS_JSON).write_text(json.dumps(record, indent=2))
        write_bag_card(built, repo_id, record)

    try:
        return write_dataset(
            episodes,
            spec,
            root,
            work,
            workers,
            overwrite,
            finish,
            # Packets, not a full decode: the encoder has just written these files and counted their frames.
            validate=lambda built: validate_dataset(built, repo_id, decode_all=False, load=False).problems,
        )
    except EncodingFailed as failed:
        kept = len(episodes) - len(failed.report.failed)
        errors = [_as_bag_error(checked.inspected[i], error) for i, error in failed.report.failed.items()]
        raise BadBagsError(
            checked.folder,
            errors,
            f"found while encoding; the {kept} other bag(s) are kept in {work}: fix them and run again "
            "with --resume to reuse the others",
        ) from None


def bags_record(
    folder: Path,
    streams: DatasetStreams,
    episodes: list[tuple[str, dict]],
    settings: BagSettings,
    vcodec: str,
    skipped: dict[str, str],
) -> dict:
    """meta/bags.json: how the dataset was made, and per episode (bag name, its record) its time base."""
    from lerobot_dvrk.core.lerobot_compat import LEROBOT_VERSION

    return {
        "converter": f"lerobot-dvrk {__version__}",
        "schema_version": SCHEMA_VERSION,
        "lerobot": str(LEROBOT_VERSION),
        "source": {"kind": "ros bags", "folder": folder.name},
        "vcodec": vcodec,
        "settings": settings.to_json(),
        "streams": streams.to_json(),
        "episodes": [
            {"episode_index": i, "bag": name, **record} for i, (name, record) in enumerate(episodes)
        ],
        "skipped_bags": skipped,
    }


def _as_bag_error(bag: InspectedBag, error: InputError) -> BagError:
    return error if isinstance(error, BagError) else BagError(bag.bag, None, str(error))


def over_bags(work: Callable, calls: list[tuple], workers: int, desc: str) -> dict[Path, object]:
    """`work(*call)` for every call, keyed by its bag (the call's first argument); a BagError is the
    result of its bag, anything else propagates."""
    results: dict[Path, object] = {}
    with progress(desc=desc, total=len(calls), unit="bag") as bar:
        if workers == 1 or len(calls) <= 1:
            for call in calls:
                results[call[0]] = _call(work, call)
                bar.update(1)
            return results
        with ProcessPoolExecutor(max_workers=min(workers, len(calls))) as pool:
            futures = {pool.submit(_call, work, call): call[0] for call in calls}
            for future in as_completed(futures):
                results[futures[future]] = future.result()
                bar.update(1)
    return results


def _call(work: Callable, call: tuple) -> object:
    try:
        return work(*call)
    except BagError as err:
        return err


def check_rate(settings: BagSettings) -> None:
    """The grid can run at any rate, but the dataset writer encodes its videos at the release's."""
    if settings.fps != FPS:
        raise BagSettingsError(
            f"--fps {settings.fps}: the dataset writer encodes videos at {FPS} fps only: use --fps {FPS}"
        )


def check_output_path(folder: Path, root: Path, overwrite: bool) -> None:
    if not folder.exists():
        raise InputError(f"{folder}: no such folder of bags")
    if root == folder or root.is_relative_to(folder):
        raise InputError(f"{root}: the output is inside the bags folder {folder}: choose another --root")
    if folder.is_relative_to(root):
        raise InputError(f"{root}: the output contains the bags folder {folder}")
    if root.exists() and not overwrite:
        raise FileExistsError(
            f"{root} already exists: pass --overwrite to replace it (or choose another --root)"
        )
