"""Training a run through LeRobot's own entry point: `lerobot-train` in a subprocess.

A subprocess per run keeps runs independent (memory, threads, logging) and leaves a log and the exact
command beside each checkpoint, so any row of the results can be re-trained by hand. Runs go through
`lerobot-dvrk train` (lerobot-train with its frames from the frame cache, lerobot_dvrk.training.cached_train):
the same training, but the videos are decoded once for all runs of a reproduction instead of 6-24
frames per item per run, which on a CPU is most of a run's time (docs/performance.md).
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from lerobot_dvrk.core.lerobot_compat.runtime import LEROBOT_TRAIN_MODULE
from lerobot_dvrk.core.lerobot_compat.tracking import TRACKER_OFF_ARGS
from lerobot_dvrk.training.experiments import Budget, Preset, Run

CHECKPOINT = Path("checkpoints") / "last" / "pretrained_model"
PROCESSOR_TRAIN_MODULE = "lerobot_dvrk.training.processor_train"


@dataclass(frozen=True)
class TrainingJob:
    run: Run
    output_dir: Path
    arguments: tuple[str, ...]
    """lerobot-train's arguments."""
    frame_cache: Path | None = None
    """The frame cache folder to train from; None = plain lerobot-train decoding the videos."""
    threads: int | None = None
    """torch threads of the training process (OMP_NUM_THREADS); None = torch's default."""
    processor_options: tuple[str, ...] | None = None
    """A LeRobot policy's options of lerobot_dvrk.training.processor_train (None: a dvrk policy)."""

    @property
    def checkpoint(self) -> Path:
        return self.output_dir / CHECKPOINT

    @property
    def launcher(self) -> list[str]:
        """The command before lerobot-train's arguments."""
        if self.processor_options is not None:
            return ["python", "-m", PROCESSOR_TRAIN_MODULE, *self.processor_options, "--"]
        if self.frame_cache is None:
            return ["lerobot-train"]
        return ["lerobot-dvrk", "train", "--frame-cache", str(self.frame_cache), "--"]

    @property
    def environment(self) -> dict[str, str]:
        return {} if self.threads is None else {"OMP_NUM_THREADS": str(self.threads)}

    @property
    def command(self) -> str:
        setting = [f"{k}={v}" for k, v in self.environment.items()]
        return shlex.join([*setting, *self.launcher, *self.arguments])


def training_job(
    run: Run,
    preset: Preset,
    dataset_root: Path,
    repo_id: str,
    train_episodes: list[int],
    train_frames: int,
    output_dir: Path,
    steps: int | None = None,
    encoder_checkpoint: Path | None = None,
    frame_caches: Path | None = None,
) -> TrainingJob:
    """The `lerobot-train` arguments of one run: its policy settings, the preset's size, the train trials.

    `frame_caches`: the folder of the frame caches, one `<size>px` folder per input size (None: plain
    lerobot-train decoding the videos).
    """
    budget = preset.budget(run)
    n_steps = steps if steps is not None else budget.steps_for(train_frames)
    policy = {"type": run.policy_type, "device": preset.device, "push_to_hub": "false"}
    if run.processor_options is not None:
        # A LeRobot policy (ACT, Diffusion): lerobot-train through processor_train with the run's
        # options, its frames decoded by LeRobot (the frame cache serves the dvrk policies only),
        # torch's default threads.
        policy.update(run.policy_args)
        arguments = _arguments(
            run, preset, dataset_root, repo_id, train_episodes, output_dir, n_steps, budget, policy
        )
        return TrainingJob(run, output_dir, tuple(arguments), processor_options=run.processor_options)
    image_size = run.image_size or preset.image_size
    policy.update(
        encoder=run.encoder,
        image_size=str(image_size),
        camera_mode=preset.camera_mode,
        **(dict(preset.extra_policy_args) if run.group is None else {}),
        **dict(run.policy_args),
    )
    if encoder_checkpoint is not None:
        policy["encoder_checkpoint"] = str(encoder_checkpoint)
    arguments = _arguments(
        run, preset, dataset_root, repo_id, train_episodes, output_dir, n_steps, budget, policy
    )
    cache = None if frame_caches is None else Path(frame_caches) / f"{image_size}px"
    return TrainingJob(run, output_dir, tuple(arguments), cache, preset.train_threads)


def _arguments(
    run: Run,
    preset: Preset,
    dataset_root: Path,
    repo_id: str,
    train_episodes: list[int],
    output_dir: Path,
    n_steps: int,
    budget: Budget,
    policy: dict[str, str],
) -> list[str]:
    """lerobot-train's arguments of a run with these `--policy.*` settings."""
    return [
        f"--dataset.repo_id={repo_id}",
        f"--dataset.root={dataset_root}",
        f"--dataset.episodes=[{','.join(str(e) for e in train_episodes)}]",
        *(f"--policy.{key}={value}" for key, value in policy.items()),
        f"--output_dir={output_dir}",
        f"--steps={n_steps}",
        f"--batch_size={budget.batch_size}",
        f"--num_workers={preset.num_workers}",
        f"--save_freq={n_steps}",
        f"--log_freq={max(1, n_steps // 10)}",
        *TRACKER_OFF_ARGS,
        *([f"--seed={run.seed}"] if run.seed is not None else []),
    ]


def train(job: TrainingJob, retrain: bool = False) -> Path:
    """Run `lerobot-train` unless the run's checkpoint already exists; returns the checkpoint."""
    if job.checkpoint.is_dir() and not retrain:
        print(f"[{job.run.name}] reusing {job.checkpoint}")
        return job.checkpoint
    if job.output_dir.exists():
        shutil.rmtree(job.output_dir)  # lerobot-train refuses an existing output dir
    log = job.output_dir.with_name(job.output_dir.name + ".log")
    log.parent.mkdir(parents=True, exist_ok=True)
    print(f"[{job.run.name}] {job.command}")
    env = {**os.environ, "HF_HUB_OFFLINE": "1", **job.environment}
    with log.open("w") as out:
        out.write(job.command + "\n")
        out.flush()
        code = subprocess.call(
            [sys.executable, "-m", *_module_launcher(job), *job.arguments],
            stdout=out,
            stderr=subprocess.STDOUT,
            env=env,
        )
    if code != 0 or not job.checkpoint.is_dir():
        tail = "\n".join(log.read_text().splitlines()[-25:])
        raise RuntimeError(f"[{job.run.name}] lerobot-train failed (exit {code}); log {log}:\n{tail}")
    return job.checkpoint


def _module_launcher(job: TrainingJob) -> list[str]:
    """`job.launcher` as `python -m` arguments, so the run uses this interpreter's environment."""
    if job.processor_options is not None:
        return [PROCESSOR_TRAIN_MODULE, *job.processor_options, "--"]
    if job.frame_cache is None:
        return [LEROBOT_TRAIN_MODULE]
    return ["lerobot_dvrk.training.cached_train", "--frame-cache", str(job.frame_cache)]
