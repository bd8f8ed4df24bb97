"""`lerobot-eval --env.type=dvrk_replay` as a user runs it, on a checkpoint of this venv's lerobot-train.

LeRobot 0.6 and 0.7 find the env plugin (the lerobot_env_dvrk distribution) by themselves, 0.4.4 is told
where it is. LeRobot 0.7 admits a checkpoint only where the env serves every input the checkpoint
declares (a dvrk policy's: each of its training cameras and its inference camera), so the env serves its
default cameras, all six; the releases before serve a policy only the cameras given.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from helpers.lerobot_cli import dataset_args, pretrained, run_script, tiny_args, train_tiny
from helpers.lerobot_policies import relative_act
from packaging.version import Version

from lerobot_dvrk.core.lerobot_compat import LEROBOT_VERSION

pytestmark = [pytest.mark.slow, pytest.mark.every_release]

DISCOVERS_ENV_PLUGINS_SINCE = Version("0.6")
"""The first lerobot-eval that imports every installed `lerobot_env_*` distribution at start-up."""
ADMITS_BY_INPUTS_SINCE = Version("0.7")
"""The first lerobot-eval that checks a checkpoint's input features against the env before loading it."""
LEROBOT_EVAL = Path(sys.executable).with_name("lerobot-eval")


def eval_args(checkpoint: Path, root: Path, out: Path, *env_args: str) -> list[str]:
    args = [f"--policy.path={checkpoint}", "--policy.device=cpu", "--env.type=dvrk_replay"]
    args += [f"--env.dataset_root={root}", "--env.episodes=4", *env_args]
    args += ["--eval.n_episodes=1", "--eval.batch_size=1", f"--output_dir={out}"]
    if LEROBOT_VERSION < DISCOVERS_ENV_PLUGINS_SINCE:
        args.append("--env.discover_packages_path=lerobot_env_dvrk")
    return args


def test_lerobot_eval_scores_a_checkpoint_on_the_replay_env(lstm_checkpoint, synthetic_dataset, tmp_path):
    metrics = tmp_path / "episodes.jsonl"
    args = eval_args(lstm_checkpoint, synthetic_dataset, tmp_path / "eval", f"--env.metrics_path={metrics}")
    run_script(LEROBOT_EVAL, *args, cwd=tmp_path)
    info = json.loads((tmp_path / "eval" / "eval_info.json").read_text())
    overall = info["overall"]
    assert overall["n_episodes"] == 1
    assert overall["avg_sum_reward"] < 0  # minus the summed position error in mm
    episode = json.loads(metrics.read_text().splitlines()[0])
    assert episode["trial"] == 4 and "policy" in episode["metrics"]
    if LEROBOT_VERSION >= ADMITS_BY_INPUTS_SINCE:  # lerobot-eval keeps the env's episode metrics itself
        (recorded,) = [e["metrics"] for task in info["per_task"] for e in task["metrics"]["per_episode"]]
        assert recorded["trial"] == 4
        assert recorded["policy/AvgPE_mm"] == pytest.approx(
            episode["metrics"]["policy"]["AvgPE_mm"], rel=1e-6
        )


def test_serving_only_the_inference_camera(lstm_checkpoint, synthetic_dataset, tmp_path):
    """The checkpoint reads p1_left at inference and was trained on all six cameras."""
    args = eval_args(lstm_checkpoint, synthetic_dataset, tmp_path / "eval", "--env.cameras=[p1_left]")
    if LEROBOT_VERSION < ADMITS_BY_INPUTS_SINCE:
        run_script(LEROBOT_EVAL, *args, cwd=tmp_path)
        assert json.loads((tmp_path / "eval" / "eval_info.json").read_text())["overall"]["n_episodes"] == 1
        return
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    done = subprocess.run(
        [str(LEROBOT_EVAL), *args], cwd=tmp_path, capture_output=True, text=True, timeout=400, env=env
    )
    assert done.returncode != 0
    assert "Checkpoint feature missing from the simulator" in done.stderr, done.stderr[-3000:]
    assert "observation.images.p1_right" in done.stderr  # the first camera the env does not serve
    assert not (tmp_path / "eval" / "eval_info.json").exists()


@pytest.mark.skipif(
    LEROBOT_VERSION < ADMITS_BY_INPUTS_SINCE,
    reason="lerobot-eval before LeRobot 0.7 forwards no calibration from an env (docs/evaluation.md)",
)
def test_a_calibrated_policy_gets_its_cameras_pose_from_the_replay_env(synthetic_dataset, tmp_path):
    checkpoint = train_tiny(
        synthetic_dataset, tmp_path / "cnn", "--policy.type=dvrk_cnn", "--policy.use_calibration=true"
    )
    assert (
        "observation.calibration.pose_arm2"
        in json.loads((checkpoint / "config.json").read_text())["input_features"]
    )
    run_script(LEROBOT_EVAL, *eval_args(checkpoint, synthetic_dataset, tmp_path / "eval"), cwd=tmp_path)
    info = json.loads((tmp_path / "eval" / "eval_info.json").read_text())
    (recorded,) = [e["metrics"] for task in info["per_task"] for e in task["metrics"]["per_episode"]]
    assert recorded["trial"] == 4 and recorded["policy/AvgPE_mm"] > 0


RELATIVE_ACT = relative_act(chunk_size=4)
HOLDS_THE_ANCHOR_SINCE = Version("0.7")
"""The first lerobot-eval that holds a relative-action policy's anchor while a chunk is served."""


@pytest.mark.skipif(Version("0.6") > LEROBOT_VERSION, reason="relative actions from LeRobot 0.6 on")
def test_lerobot_eval_scores_a_relative_act_on_the_replay_env(synthetic_dataset, tmp_path):
    """LeRobot's ACT trained on motions from the measured pose, run by lerobot-eval as it is: chunks of 2
    served from one anchor where lerobot-eval holds it (0.7), a new chunk every step before."""
    n_action_steps = 2 if LEROBOT_VERSION >= HOLDS_THE_ANCHOR_SINCE else 1
    run = tmp_path / "act"
    tiny = [a for a in tiny_args() if not a.startswith("--policy.image_size")]
    run_script(
        sys.executable,
        *RELATIVE_ACT,
        f"--policy.n_action_steps={n_action_steps}",
        "--policy.device=cpu",
        *dataset_args(synthetic_dataset),
        *tiny,
        "--steps=1",
        f"--output_dir={run}",
        cwd=tmp_path,
    )
    metrics = tmp_path / "episodes.jsonl"
    args = eval_args(
        pretrained(run, 1), synthetic_dataset, tmp_path / "eval", f"--env.metrics_path={metrics}"
    )
    run_script(LEROBOT_EVAL, *args, cwd=tmp_path)
    episode = json.loads(metrics.read_text().splitlines()[0])
    scored = episode["metrics"]["policy"]
    assert episode["trial"] == 4 and 0 < scored["AvgPE_mm"] < 5  # motions from the pose: millimetres at most
