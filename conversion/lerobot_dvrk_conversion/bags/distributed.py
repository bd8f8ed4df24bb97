"""The bag conversion beyond one machine: the per-bag job as a datatrove pipeline step, the shards
merged with LeRobot's `aggregate_datasets` (the way LeRobot ports its own large datasets).

- `plan_bags` (on the machine that launches the jobs) lists every bag's topics and decides the dataset's
  streams, so that every shard gets the same features; unreadable bags and bags lacking a stream are
  reported there, before any job starts.
- `ConvertBagShards`, run by any datatrove executor over N tasks: task r reads, checks and encodes bags
  r, r + N, ... each into a one-episode dataset of its own (`<shards>/<index>`), with the same writer as
  `convert-bags`. A shard finished by an earlier run from the same bag and settings is kept, so a
  rerun does only what is missing. A bad bag fails its task (or, with `skip_bad`, is recorded and left).
- `MergeBagShards`, one task, after all of them: `aggregate_datasets` of the shards in bag order, this
  converter's record and card, validation, then one atomic rename to the output.

Requires the `distributed` extra (datatrove); nothing here schedules anything itself.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path

from datatrove.executor import LocalPipelineExecutor
from datatrove.pipeline.base import PipelineStep

from lerobot_dvrk_conversion.atomic import move_into_place
from lerobot_dvrk_conversion.bags.card import write_bag_card
from lerobot_dvrk_conversion.bags.convert import (
    BAGS_JSON,
    bags_record,
    check_output_path,
    check_rate,
    survey_bags,
)
from lerobot_dvrk_conversion.bags.discover import bag_name
from lerobot_dvrk_conversion.bags.errors import BadBagsError, BagError
from lerobot_dvrk_conversion.bags.features import DatasetStreams, bag_features
from lerobot_dvrk_conversion.bags.inspection import episode_source, fingerprint, inspect_bag
from lerobot_dvrk_conversion.bags.settings import BagSettings
from lerobot_dvrk_conversion.dataset_writer import DatasetSpec, EncodingFailed, write_dataset
from lerobot_dvrk_conversion.validate import validate_dataset

SKIPPED = "skipped.json"


@dataclass(frozen=True)
class BagPlan:
    """Everything a job needs to convert its share of the bags (plain values: it travels pickled)."""

    folder: Path
    bags: tuple[Path, ...]
    found: tuple[dict[str, str], ...]
    """Per bag, stream -> the topic the bag records it on."""
    streams: DatasetStreams
    settings: BagSettings
    repo_id: str
    root: Path
    shards: Path
    """A folder every task can write (on a cluster: a shared file system)."""
    vcodec: str = "libsvtav1"
    skip_bad: bool = False
    skipped: tuple[BagError, ...] = ()
    """Bags the plan already left out (`skip_bad`)."""

    def shard(self, index: int) -> Path:
        return self.shards / f"{index:06d}"


def plan_bags(
    bags_dir: Path | str,
    repo_id: str,
    root: Path | str,
    shards: Path | str,
    settings: BagSettings | None = None,
    vcodec: str = "libsvtav1",
    skip_bad: bool = False,
    overwrite: bool = False,
    workers: int = 1,
) -> BagPlan:
    """List every bag's topics and decide the dataset's streams; raises BadBagsError for bags that cannot
    be read or lack a stream (unless `skip_bad`), FileExistsError for an output without `overwrite`."""
    settings = settings or BagSettings()
    check_rate(settings)
    folder, root = Path(bags_dir).resolve(), Path(root).resolve()
    check_output_path(folder, root, overwrite)
    surveyed = survey_bags(folder, settings, workers)
    bad = surveyed.bad
    if bad and not skip_bad:
        raise BadBagsError(folder, list(bad.values()), "no job was started; fix them, or pass skip_bad")
    good = tuple(surveyed.good)
    if not good:
        raise BadBagsError(folder, list(bad.values()), "every bag is bad")
    return BagPlan(
        folder=folder,
        bags=good,
        found=tuple(surveyed.found[bag] for bag in good),
        streams=surveyed.streams,
        settings=settings,
        repo_id=repo_id,
        root=root,
        shards=Path(shards).resolve(),
        vcodec=vcodec,
        skip_bad=skip_bad,
        skipped=tuple(bad[bag] for bag in surveyed.bags if bag in bad),
    )


class ConvertBagShards(PipelineStep):
    """Task r of N: bags r, r + N, ... of the plan, each into its own one-episode shard."""

    name = "dVRK bags -> LeRobot shards"
    type = "lerobot-dvrk"

    def __init__(self, plan: BagPlan, encode_workers: int = 1):
        super().__init__()
        self.plan = plan
        self.encode_workers = encode_workers
        """Processes encoding a bag's cameras (1 inside an executor's worker, which may have no children)."""

    def run(self, data=None, rank: int = 0, world_size: int = 1):
        for index in range(rank, len(self.plan.bags), world_size):
            try:
                self._convert(index)
                self.stat_update("bags converted")
            except BagError as error:
                if not self.plan.skip_bad:
                    raise BadBagsError(self.plan.folder, [error], "its task stopped") from error
                _write_skipped(self.plan.shard(index), error)
                self.stat_update("bags skipped")
        return data

    def _convert(self, index: int) -> None:
        plan, bag = self.plan, self.plan.bags[index]
        shard = plan.shard(index)
        expected = fingerprint(bag, plan.settings, plan.streams)
        if _finished(shard, expected):
            return
        inspected = inspect_bag(bag, plan.folder, plan.found[index], plan.streams, plan.settings)
        spec = DatasetSpec(
            plan.repo_id, bag_features(plan.streams), vcodec=plan.vcodec, fps=plan.settings.fps
        )

        def finish(built: Path) -> None:
            record = {"fingerprint": expected, "episode": {"bag": inspected.name, **inspected.record}}
            (built / BAGS_JSON).write_text(json.dumps(record, indent=2))

        shutil.rmtree(shard, ignore_errors=True)
        shutil.rmtree(shard.with_suffix(".skipped"), ignore_errors=True)
        try:
            write_dataset(
                [episode_source(inspected, plan.settings, plan.streams)],
                spec,
                shard,
                shard.with_name(f".{shard.name}.work"),
                self.encode_workers,
                finish=finish,
            )
        except EncodingFailed as failed:
            raise next(iter(failed.report.failed.values())) from None
        shutil.rmtree(shard.with_name(f".{shard.name}.work"), ignore_errors=True)


class MergeBagShards(PipelineStep):
    """One task after every ConvertBagShards task: the shards merged into the dataset at the plan's root."""

    name = "LeRobot shards -> dataset"
    type = "lerobot-dvrk"

    def __init__(self, plan: BagPlan, overwrite: bool = False, keep_shards: bool = False):
        super().__init__()
        self.plan = plan
        self.overwrite = overwrite
        self.keep_shards = keep_shards

    def run(self, data=None, rank: int = 0, world_size: int = 1):
        from lerobot_dvrk.core.lerobot_compat.datasets import aggregate_datasets

        plan = self.plan
        done, skipped = [], list(plan.skipped)
        for index, bag in enumerate(plan.bags):
            shard = plan.shard(index)
            if (shard / BAGS_JSON).is_file():
                done.append(shard)
            elif (shard.with_suffix(".skipped") / SKIPPED).is_file():
                skipped.append(_read_skipped(shard, bag))
            else:
                raise RuntimeError(f"{shard}: no finished shard for {bag}: rerun the conversion jobs first")
        if not done:
            raise BadBagsError(plan.folder, skipped, "every bag is bad")
        built = plan.shards / "dataset"
        shutil.rmtree(built, ignore_errors=True)
        aggregate_datasets(
            repo_ids=[plan.repo_id] * len(done), aggr_repo_id=plan.repo_id, roots=done, aggr_root=built
        )
        recorded = [json.loads((shard / BAGS_JSON).read_text())["episode"] for shard in done]
        episodes = [(e["bag"], {k: v for k, v in e.items() if k != "bag"}) for e in recorded]
        reasons = {bag_name(Path(e.bag), plan.folder): e.reason for e in skipped}
        record = bags_record(plan.folder, plan.streams, episodes, plan.settings, plan.vcodec, reasons)
        (built / BAGS_JSON).write_text(json.dumps(record, indent=2))
        write_bag_card(built, plan.repo_id, record)
        problems = validate_dataset(built, plan.repo_id, decode_all=False, load=False).problems
        if problems:
            raise RuntimeError(
                f"the merged dataset for {plan.root} failed validation:\n  " + "\n  ".join(problems)
            )
        move_into_place(built, plan.root, self.overwrite)
        if not self.keep_shards:
            shutil.rmtree(plan.shards, ignore_errors=True)
        return data


def _finished(shard: Path, expected: dict) -> bool:
    path = shard / BAGS_JSON
    return path.is_file() and json.loads(path.read_text()).get("fingerprint") == expected


def _write_skipped(shard: Path, error: BagError) -> None:
    marker = shard.with_suffix(".skipped")
    marker.mkdir(parents=True, exist_ok=True)
    (marker / SKIPPED).write_text(
        json.dumps({"bag": error.bag, "topic": error.topic, "problem": error.problem})
    )


def _read_skipped(shard: Path, bag: Path) -> BagError:
    saved = json.loads((shard.with_suffix(".skipped") / SKIPPED).read_text())
    return BagError(bag, saved["topic"], saved["problem"])


def local_executors(
    plan: BagPlan, tasks: int, workers: int, logging_dir: Path, overwrite: bool = False
) -> tuple[LocalPipelineExecutor, LocalPipelineExecutor]:
    """The conversion (`tasks` tasks, `workers` at once) and the merge that depends on it, on this
    machine; `merge.run()` runs both. On a cluster use datatrove's SlurmPipelineExecutor the same way."""
    convert = LocalPipelineExecutor(
        pipeline=[ConvertBagShards(plan)],
        tasks=tasks,
        workers=workers,
        logging_dir=str(logging_dir / "convert"),
    )
    merge = LocalPipelineExecutor(
        pipeline=[MergeBagShards(plan, overwrite)],
        tasks=1,
        workers=1,
        logging_dir=str(logging_dir / "merge"),
        depends=convert,
    )
    return convert, merge
