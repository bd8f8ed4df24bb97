"""LeRobot's own dataset tools on a conversion: `lerobot-edit-dataset --operation.type info` and the
viewer, `lerobot-dataset-viz`, whose lines for state and action carry the features' names."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from lerobot_dvrk.core.lerobot_compat.datasets import LeRobotDataset
from lerobot_dvrk.core.schema import ACTION, POSE_NAMES, STATE

REPO = "local/dvrk_synthetic"


def _run(script: str, *args: str, cwd: Path) -> str:
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1"}
    command = [str(Path(sys.executable).with_name(script)), *args]
    done = subprocess.run(command, capture_output=True, text=True, env=env, cwd=cwd, timeout=300)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    return done.stdout + done.stderr


@pytest.mark.slow
def test_edit_dataset_info_describes_the_conversion(synthetic_dataset, tmp_path):
    where = ["--repo_id", REPO, "--root", str(synthetic_dataset)]
    out = _run("lerobot-edit-dataset", *where, "--operation.type", "info", cwd=tmp_path)
    assert "Total episode: 4" in out and "FPS: 25" in out


@pytest.mark.slow
def test_the_viewer_names_the_state_and_action_lines(synthetic_dataset, tmp_path):
    try:
        from lerobot_dvrk.core.lerobot_compat.datasets import viewer_series_names

        dataset = LeRobotDataset(REPO, root=synthetic_dataset)
        names = {key: viewer_series_names(dataset, key) for key in (STATE, ACTION)}
    except ImportError as error:
        pytest.skip(f"lerobot-dataset-viz is not usable here ({error}): pip install 'lerobot[viz]'")
    assert names == {STATE: POSE_NAMES, ACTION: POSE_NAMES}
    _run(
        "lerobot-dataset-viz", "--repo-id", REPO, "--root", str(synthetic_dataset), "--episode-index", "1",
        "--save", "1", "--output-dir", str(tmp_path / "rrd"), "--num-workers", "0", cwd=tmp_path,
    )  # fmt: skip
    recording = next((tmp_path / "rrd").glob("*.rrd"))
    assert recording.stat().st_size > 100_000  # six cameras' frames and the vectors of the episode
