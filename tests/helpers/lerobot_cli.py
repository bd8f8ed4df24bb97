"""LeRobot's console scripts (lerobot-train, lerobot-eval) run as a user runs them: in a subprocess."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from packaging.version import Version

from lerobot_dvrk.core.lerobot_compat import LEROBOT_VERSION
from lerobot_dvrk.core.lerobot_compat.tracking import tracker_off_args

REPO_ID = "local/dvrk_synthetic"


def tiny_args(release: Version | str = LEROBOT_VERSION) -> list[str]:
    """lerobot-train arguments of the tiny runs, for the lerobot-train of LeRobot `release`: 32 px
    inputs, batches of 2, no DataLoader workers, no experiment tracker."""
    return ["--policy.image_size=32", "--batch_size=2", "--num_workers=0", "--log_freq=1"] + list(
        tracker_off_args(release)
    )


TINY = tiny_args()
"""`tiny_args` of this venv's lerobot-train."""
LSTM = ("--policy.type=dvrk_lstm", "--policy.n_obs_steps=2")
"""The dvrk_lstm of the tiny runs: a 2-step window."""


def run_script(script: Path | str, *args: str, cwd: Path, timeout: float = 400) -> str:
    """Run a console script with one torch thread (see helpers.policy_batches.single_thread); fails the
    test with the end of its output if it exits non-zero; returns its stdout and stderr."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    result = subprocess.run(
        [str(script), *args], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env
    )
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-4000:]
    return result.stdout + result.stderr


def lerobot_train(*args: str, cwd: Path, script: Path | None = None, timeout: float = 400) -> str:
    """lerobot-train of this environment (or `script`, another venv's)."""
    script = script or Path(sys.executable).with_name("lerobot-train")
    return run_script(script, *args, cwd=cwd, timeout=timeout)


def dataset_args(root: Path) -> list[str]:
    return [f"--dataset.repo_id={REPO_ID}", f"--dataset.root={root}", "--policy.push_to_hub=false"]


def pretrained(run: Path, step: int) -> Path:
    """A checkpoint's pretrained_model folder, after checking it has what loading needs."""
    folder = run / "checkpoints" / f"{step:06d}" / "pretrained_model"
    for name in ("config.json", "model.safetensors", "policy_preprocessor.json", "policy_postprocessor.json"):
        assert (folder / name).is_file(), f"{name} missing in {folder}"
    return folder


def train_tiny(
    root: Path,
    run: Path,
    *policy_args: str,
    steps: int = 2,
    script: Path | None = None,
    release: Version | str = LEROBOT_VERSION,
) -> Path:
    """A tiny lerobot-train run from scratch on the CPU (`script`: another venv's lerobot-train, of LeRobot
    `release`); returns its last checkpoint's pretrained_model."""
    lerobot_train(
        "--policy.device=cpu",
        *policy_args,
        *dataset_args(root),
        *tiny_args(release),
        f"--steps={steps}",
        f"--output_dir={run}",
        cwd=run.parent,
        script=script,
    )
    return pretrained(run, steps)
