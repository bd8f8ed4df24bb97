"""A bag dataset and a conversion of the release merge with LeRobot's own `lerobot-edit-dataset`, and
`lerobot-train --policy.type=dvrk_lstm` trains on the bag episodes of the result."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers.conversion_checks import frames
from helpers.lerobot_cli import LSTM, TINY, lerobot_train, pretrained, run_script

from lerobot_dvrk.core.lerobot_compat import formats
from lerobot_dvrk.core.schema import NOT_A_TRIAL, SOURCE_TRIAL
from lerobot_dvrk_conversion.convert import convert_release
from lerobot_dvrk_conversion.synth import write_synthetic_release


@pytest.mark.slow
def test_a_bag_dataset_merges_with_the_release_and_dvrk_lstm_trains_on_its_episodes(
    converted, tmp_path, monkeypatch
):
    home = tmp_path / "home"
    raw = write_synthetic_release(tmp_path / "raw" / "Data", trials=[3], samples=30)
    convert_release(raw, "local/dlfd", home / "local" / "dlfd", vcodec="h264", workers=2)
    shutil.copytree(converted["sqlite3"], home / "local" / "bags")
    monkeypatch.setenv("HF_LEROBOT_HOME", str(home))  # the merge reads and writes <home>/<repo_id>
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    # --repo_id names the merged dataset for LeRobot 0.4.4, --new_repo_id from 0.6 on
    run_script(
        Path(sys.executable).with_name("lerobot-edit-dataset"),
        "--operation.type=merge",
        "--operation.repo_ids=['local/bags', 'local/dlfd']",
        "--repo_id=local/merged",
        "--new_repo_id=local/merged",
        cwd=tmp_path,
    )
    merged = home / "local" / "merged"
    info = json.loads((merged / formats.INFO_PATH).read_text())
    assert info["total_episodes"] == 3
    rows = frames(merged)
    trials = [int(np.unique(rows[SOURCE_TRIAL][rows["episode_index"] == e])[0]) for e in range(3)]
    assert trials == [NOT_A_TRIAL, NOT_A_TRIAL, 3]

    run = tmp_path / "run"
    lerobot_train(
        "--policy.device=cpu",
        *LSTM,
        "--dataset.repo_id=local/merged",
        f"--dataset.root={merged}",
        "--dataset.episodes=[0, 1]",
        "--policy.push_to_hub=false",
        *TINY,
        "--steps=2",
        f"--output_dir={run}",
        cwd=tmp_path,
    )
    pretrained(run, 2)
