"""The closed loop of a real arm's path: each trial served by `lerobot-dvrk sim` over ROS 2, the policy
driving it through LeRobot's lerobot-rollout (`lerobot-dvrk rollout`, the `dvrk` robot), the recording
imported with the release's features and scored as the in-process loop is (closed_loop_metrics).

The sim plays in step with the robot (lerobot_robot_dvrk.sim.timeline): frame i of the recording is
sample i of the trial, however slow the loop. That lockstep is checked on every frame: arm 1, which
replays the trial, must show sample i at frame i (`lockstep` and `repeated_samples` in the metrics; a
sample seen twice is dropped from the second time on). The guard's answers are those the robot gave:
its check replayed on the recording's commands and measured poses. A refused command stops
lerobot-rollout; the recording then ends early and the run says so.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lerobot_dvrk.core.schema import ACTION, ARM1_POSE, FPS, STATE, TASK
from lerobot_dvrk.evaluation.closed_loop import episode_vectors
from lerobot_dvrk.evaluation.closed_loop_runner import ClosedLoopResult, scored
from lerobot_dvrk.evaluation.replay_data import ReplayDataset
from lerobot_robot_dvrk.recording.rewrite import rewrite_recording
from lerobot_robot_dvrk.safety import CommandGuard, CommandRefused, DvrkSafetyConfig

SIM_READY = "waiting for the first servo_cp"
NO_REWIND_S = "600"
"""The sim's `--restart-after`: one episode a trial, so a loaded machine's pause never rewinds it."""
SIM_START_S = 600.0
ROLLOUT_ARGS = (
    "--strategy.type=episodic",
    "--strategy.reset_to_initial_position=false",
    "--return_to_initial_position=false",
    "--play_sounds=false",
    "--device=cpu",
    "--dataset.num_episodes=1",
    "--dataset.reset_time_s=0.5",
    "--dataset.push_to_hub=false",
    "--dataset.rgb_encoder.vcodec=h264",
    "--dataset.streaming_encoding=true",
    "--dataset.encoder_threads=1",
)


class RosClosedLoopError(RuntimeError):
    """The ROS path could not run a trial; the message names the trial and the log to read."""


def guard_answers(states: np.ndarray, commands: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which commands the robot's guard (default limits) shortened and refused, against the measured
    poses it checked them against (the same check, replayed)."""
    from lerobot_dvrk.evaluation.closed_loop_sim import SHORTENED_M

    guard = CommandGuard(DvrkSafetyConfig())
    shortened, refused = np.zeros(len(states), bool), np.zeros(len(states), bool)
    for t, (state, command) in enumerate(zip(states, commands, strict=True)):
        try:
            checked = guard.check(command, state)
        except CommandRefused:
            refused[t] = True
            guard.forget()
            continue
        shortened[t] = checked.shortened and np.linalg.norm(checked.pose[:3] - command[:3]) > SHORTENED_M
    return shortened, refused


def lockstep_frames(recorded_arm1: np.ndarray, trial_arm1: np.ndarray) -> tuple[list[int], int]:
    """The recording's frame of each trial sample, in order (the first of a repeated one), and how many
    frames before the last sample repeated one; RosClosedLoopError if a frame skipped a sample.

    Frames are matched by arm 1's position, which the sim replays and the robot passes on unchanged
    (after the trial the sim holds its last sample: those frames are not counted)."""
    frames, repeated, sample = [], 0, -1
    for frame, row in enumerate(recorded_arm1[:, :3]):
        if np.array_equal(row, trial_arm1[sample + 1, :3]):
            sample += 1
            frames.append(frame)
            if sample == len(trial_arm1) - 1:
                break
        elif sample >= 0 and np.array_equal(row, trial_arm1[sample, :3]):
            repeated += 1
        else:
            raise RosClosedLoopError(
                f"frame {frame} shows no trial sample after {sample}: the loop lost step"
            )
    return frames, repeated


class RosClosedLoop:
    """Runs policies through the ROS sim and lerobot-rollout, trial by trial, in `work`: each episode
    `time_factor` times the trial's length (the sim holds the last sample after it), `rollout_args` and
    `sim_args` added to lerobot-rollout's and the sim's arguments."""

    def __init__(
        self,
        data: ReplayDataset,
        work: Path,
        rollout_args: Sequence[str] = (),
        time_factor: float = 3.0,
        domain: int | None = None,
        sim_args: Sequence[str] = (),
    ):
        self.data = data
        self.sim_args = list(sim_args)
        self.work = Path(work)
        self.rollout_args = list(rollout_args)
        self.time_factor = time_factor
        self.domain = domain if domain is not None else 100 + os.getpid() % 100

    def _env(self) -> dict[str, str]:
        return {
            **os.environ,
            "ROS_DOMAIN_ID": str(self.domain),
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
            "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1"),
        }

    def run(self, name: str, policy: Path, trials: Sequence[int]) -> list[ClosedLoopResult]:
        return [self.trial(name, policy, trial) for trial in trials]

    def trial(self, name: str, policy: Path, trial: int) -> ClosedLoopResult:
        folder = self.work / name / f"trial_{trial:02d}"
        folder.mkdir(parents=True, exist_ok=True)
        episode = self.data.load(trial)
        recording = folder / "rollout"
        sim_out = folder / "sim.out"
        command = [sys.executable, "-m", "lerobot_dvrk.cli", "sim", "--dataset.root", str(self.data.root)]
        with sim_out.open("w") as out:
            sim = subprocess.Popen(
                [*command, "--trial", str(trial), "--restart-after", NO_REWIND_S, *self.sim_args],
                stdout=out,
                stderr=subprocess.STDOUT,
                env=self._env(),
            )
            try:
                self._wait_ready(sim, sim_out, trial)
                episode_s = len(episode) / FPS * self.time_factor
                rollout = [
                    sys.executable, "-m", "lerobot_dvrk.cli", "rollout", "--", "--robot.type=dvrk",
                    f"--policy.path={policy}", f"--fps={FPS}", f"--task={TASK}", *ROLLOUT_ARGS,
                    f"--dataset.repo_id=local/rollout_{trial:02d}", f"--dataset.root={recording}",
                    f"--dataset.episode_time_s={episode_s:.2f}", f"--dataset.fps={FPS}", *self.rollout_args,
                ]  # fmt: skip
                log = folder / "rollout.log"
                with log.open("w") as rollout_log:
                    done = subprocess.run(
                        rollout, stdout=rollout_log, stderr=subprocess.STDOUT, env=self._env()
                    )
                if done.returncode != 0:
                    raise RosClosedLoopError(
                        f"trial {trial}: lerobot-rollout failed ({done.returncode}); see {log}"
                    )
            finally:
                sim.send_signal(signal.SIGINT)
                sim.wait(timeout=60)
        imported = folder / "imported"
        if not imported.exists():
            rewrite_recording(recording, imported)
        return self._score(trial, episode, episode_vectors(imported, (STATE, ACTION, ARM1_POSE))[0])

    def _wait_ready(self, sim: subprocess.Popen, output: Path, trial: int) -> None:
        deadline = time.monotonic() + SIM_START_S
        while SIM_READY not in output.read_text():
            if sim.poll() is not None or time.monotonic() > deadline:
                raise RosClosedLoopError(
                    f"trial {trial}: the sim did not start: {output.read_text()[-1500:]}"
                )
            time.sleep(0.2)

    @staticmethod
    def _score(trial: int, episode, recorded: dict[str, np.ndarray]) -> ClosedLoopResult:
        frames, repeated = lockstep_frames(recorded[ARM1_POSE], episode.vectors[ARM1_POSE].astype(np.float64))
        n = len(episode)
        if len(frames) < n:
            raise RosClosedLoopError(
                f"trial {trial}: the rollout recorded {len(frames)} of its {n} samples (a refused command "
                "stops lerobot-rollout; a slow loop needs a longer episode): see its rollout.log"
            )
        states, commands = recorded[STATE][frames], recorded[ACTION][frames]
        shortened, refused = guard_answers(states, commands)
        sent = np.where(refused[:, None], np.nan, commands)
        return scored(
            episode,
            states,
            commands,
            sent,
            shortened,
            refused,
            lockstep=repeated == 0,
            repeated_samples=repeated,
        )
