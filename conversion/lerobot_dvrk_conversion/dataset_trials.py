"""Which d-lfd trial each episode of a dataset holds, whatever LeRobot's dataset tools did to it.

The `source.trial` feature is on every frame, and every tool (delete, split, merge, remove a feature,
recompute stats) carries features; the `trial` column of meta/episodes is the converter's own and goes
when a tool rebuilds meta/episodes. So the feature is read, the column only where there is no feature.
"""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from lerobot_dvrk.core.schema import NOT_A_TRIAL, SOURCE_TRIAL


def episode_trials(root: Path | str) -> dict[int, int]:
    """Episode index -> its trial (NOT_A_TRIAL for an episode recorded elsewhere), in episode order.
    Raises ValueError when the dataset says neither."""
    root = Path(root)
    episodes = pa.concat_tables(
        [pq.read_table(p) for p in sorted((root / "meta" / "episodes").glob("*/*.parquet"))],
        promote_options="default",
    )
    indices = episodes.column("episode_index").to_pylist()
    files = sorted((root / "data").glob("*/*.parquet"))
    if files and SOURCE_TRIAL in pq.read_schema(files[0]).names:
        data = pa.concat_tables([pq.read_table(p, columns=["episode_index", SOURCE_TRIAL]) for p in files])
        trials = dict(
            zip(data.column("episode_index").to_pylist(), data.column(SOURCE_TRIAL).to_pylist(), strict=True)
        )
        return {int(e): int(trials[e]) for e in indices}
    if "trial" in episodes.column_names:
        return {int(e): int(t) for e, t in zip(indices, episodes.column("trial").to_pylist(), strict=True)}
    raise ValueError(
        f"{root}: neither a {SOURCE_TRIAL} feature nor a trial column in meta/episodes: the episodes do not "
        "say which d-lfd trials they hold (convert the raw trials with `lerobot-dvrk convert`)"
    )


def trial_episodes(root: Path | str) -> dict[int, int]:
    """Trial -> its episode index, for the episodes that are d-lfd trials."""
    return {trial: episode for episode, trial in episode_trials(root).items() if trial != NOT_A_TRIAL}
