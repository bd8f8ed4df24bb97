"""The per-bag job under datatrove's local executor, merged with LeRobot's aggregate_datasets: the same
dataset as one `convert_bags` run."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers.bags import REPO
from helpers.conversion_checks import episodes, frames

from lerobot_dvrk.core.lerobot_compat import formats
from lerobot_dvrk_conversion.validate import validate_dataset

pytest.importorskip("datatrove", reason="the distributed extra (datatrove) is not installed")
pytestmark = pytest.mark.slow  # datatrove's executors run the tasks in processes of their own


def test_datatrove_tasks_then_a_merge_give_the_one_machine_dataset(bag_folders, converted, tmp_path):
    from lerobot_dvrk_conversion.bags.distributed import local_executors, plan_bags

    root = tmp_path / "dataset"
    plan = plan_bags(bag_folders["ros1"], REPO, root, tmp_path / "shards", vcodec="h264")
    convert, merge = local_executors(plan, tasks=2, workers=2, logging_dir=tmp_path / "logs")
    merge.run()
    assert not (tmp_path / "shards").exists()
    single = converted["ros1"]
    info, expected = (json.loads((r / formats.INFO_PATH).read_text()) for r in (root, single))
    assert info["features"] == expected["features"]
    assert (info["total_episodes"], info["total_frames"]) == (
        expected["total_episodes"],
        expected["total_frames"],
    )
    ours, theirs = frames(root), frames(single)
    for key in expected["features"]:
        if expected["features"][key]["dtype"] != "video":
            np.testing.assert_array_equal(
                np.stack(ours[key].to_numpy()), np.stack(theirs[key].to_numpy()), key
            )
    assert episodes(root)["length"].tolist() == episodes(single)["length"].tolist()
    record, single_record = (json.loads((r / "meta" / "bags.json").read_text()) for r in (root, single))
    assert record["episodes"] == single_record["episodes"]
    assert validate_dataset(root, REPO, decode_all=True, load=True).problems == []
