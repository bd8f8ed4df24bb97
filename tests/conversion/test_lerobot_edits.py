"""A conversion edited by LeRobot's own `lerobot-edit-dataset` still knows its trials, the authors'
split and its calibration, validates (saying what the edit dropped), and evaluates and trains.

Each operation runs as a user runs it: LeRobot's console script, in a subprocess.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers.lerobot_cli import LSTM, TINY

from lerobot_dvrk.core.lerobot_compat import LEROBOT_VERSION
from lerobot_dvrk_conversion.calibration import dataset_calibration
from lerobot_dvrk_conversion.convert import convert_release
from lerobot_dvrk_conversion.dataset_trials import episode_trials
from lerobot_dvrk_conversion.synth import write_synthetic_release
from lerobot_dvrk_conversion.validate import validate_dataset

pytestmark = [
    pytest.mark.every_release,
    pytest.mark.slow,
    pytest.mark.skipif(
        LEROBOT_VERSION.minor < 6,
        reason="LeRobot 0.4.4's lerobot-edit-dataset has no --new_root and no recompute_stats: the edits are "
        "tested under 0.6.1 and 0.7.1",
    ),
]


def _edit(home: Path, *args: str) -> None:
    """LeRobot's lerobot-edit-dataset, datasets found by repo id under `home`."""
    script = Path(sys.executable).with_name("lerobot-edit-dataset")
    env = {**os.environ, "HF_LEROBOT_HOME": str(home), "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1"}
    done = subprocess.run([str(script), *args], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-4000:]


@pytest.fixture(scope="module")
def edits(tmp_path_factory) -> dict[str, Path]:
    """Conversions a (trials 1, 2, 55: 55 is one of the authors' test trials) and b (trial 3) under one
    LeRobot home, and each edit of them."""
    base = tmp_path_factory.mktemp("edits")
    raw = write_synthetic_release(base / "raw", trials=[1, 2, 3, 55], seed=5, samples=30)
    home = base / "home"
    convert_release(raw, "local/a", home / "local" / "a", trials=[1, 2, 55], vcodec="h264", workers=2)
    convert_release(raw, "local/b", home / "local" / "b", trials=[3], vcodec="h264", workers=2)
    a = ["--repo_id", "local/a", "--root", str(home / "local" / "a")]
    _edit(home, *a, "--new_repo_id", "local/deleted", "--operation.type", "delete_episodes",
          "--operation.episode_indices", "[0]")  # fmt: skip
    _edit(home, *a, "--new_root", str(home / "split"), "--operation.type", "split",
          "--operation.splits", '{"first": [0, 1], "rest": [2]}')  # fmt: skip
    _edit(home, "--new_repo_id", "local/merged", "--operation.type", "merge",
          "--operation.repo_ids", "[local/a, local/b]")  # fmt: skip
    _edit(home, *a, "--new_repo_id", "local/removed", "--operation.type", "remove_feature",
          "--operation.feature_names", "[observation.target.position]")  # fmt: skip
    out = {
        "deleted": home / "local" / "deleted",
        "split": home / "split" / "rest",
        "merged": home / "local" / "merged",
        "removed": home / "local" / "removed",
    }
    _edit(home, *a, "--new_repo_id", "local/restats", "--operation.type", "recompute_stats")
    out["recomputed"] = home / "local" / "restats"
    return {"original": home / "local" / "a", **out}


EXPECTED_TRIALS = {
    "deleted": [2, 55],
    "split": [55],
    "merged": [1, 2, 55, 3],
    "removed": [1, 2, 55],
    "recomputed": [1, 2, 55],
}


@pytest.mark.parametrize("edit", list(EXPECTED_TRIALS))
def test_the_edited_dataset_still_knows_its_trials_split_and_calibration(edits, edit):
    root = edits[edit]
    assert list(episode_trials(root).values()) == EXPECTED_TRIALS[edit]
    validation = validate_dataset(root, decode_all=False)
    assert validation.problems == []
    original = json.loads((edits["original"] / "meta/calibration.json").read_text())["cameras"]
    rebuilt = dataset_calibration(root)["cameras"]
    for camera, calibration in original.items():
        for arm, pose in calibration["pose_in_base_mm"].items():  # float32 per-frame features: 1e-4 mm
            np.testing.assert_allclose(rebuilt[camera]["pose_in_base_mm"][arm], pose, atol=1e-3)
        np.testing.assert_allclose(
            rebuilt[camera]["intrinsic_matrix"], calibration["intrinsic_matrix"], rtol=1e-6
        )


def test_validation_says_what_an_edit_dropped_and_what_still_works(edits):
    notes = "\n".join(validate_dataset(edits["deleted"], decode_all=False).notes)
    assert "no trial and split columns" in notes and "source.trial" in notes
    assert "no meta/calibration.json" in notes and "observation.calibration" in notes
    assert "no meta/conversion.json" in notes
    # trial 55 is a test trial, which LeRobot's rebuilt info.json puts in "train"
    assert "are not the authors' split" in notes and "'test': '1:2'" in notes
    removed = "\n".join(validate_dataset(edits["removed"], decode_all=False).notes)
    assert "observation.target.position" in removed and "no policy reads" in removed
    assert validate_dataset(edits["original"], decode_all=False).notes == []


def test_train_and_evaluate_on_edited_datasets(edits, tmp_path):
    """lerobot-train on a merge, then `lerobot-dvrk evaluate --episodes <trials>` on what a delete left."""
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1"}
    train = [
        str(Path(sys.executable).with_name("lerobot-train")), *LSTM, *TINY,
        "--policy.device=cpu", "--policy.push_to_hub=false", "--dataset.repo_id=local/merged",
        f"--dataset.root={edits['merged']}", "--steps=1", f"--output_dir={tmp_path / 'train'}",
    ]  # fmt: skip
    done = subprocess.run(train, capture_output=True, text=True, env=env, timeout=400)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    checkpoint = tmp_path / "train" / "checkpoints" / "000001" / "pretrained_model"
    evaluate = [
        str(Path(sys.executable).with_name("lerobot-dvrk")), "--quiet", "evaluate",
        "--policy.path", str(checkpoint), "--dataset.root", str(edits["deleted"]),
        "--episodes", "55", "--out", str(tmp_path / "eval"), "--no-plots",
    ]  # fmt: skip
    done = subprocess.run(evaluate, capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "| 55 |" in done.stdout  # the report's row of trial 55
