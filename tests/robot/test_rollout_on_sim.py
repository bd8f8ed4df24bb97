"""A dvrk_lstm trained on the conversion drives the simulated dVRK through LeRobot's lerobot-rollout: two
recorded episodes at 25 Hz beside a CPU burner, imported with the release's features, scored against the
trial, every goal the sim received held to the limits (`checked_sim`); and what lerobot-rollout would
do on its own afterwards (return to the initial position) is refused by the robot. LeRobot records an
episode for `episode_time_s` of wall time, so the frames it holds depend on the machine's speed: the
test checks what holds at any speed (every frame a trial sample, in order).

lerobot-rollout runs through `lerobot-dvrk rollout` (LeRobot's own script, one step added to the
policy's preprocessor, lerobot_dvrk.evaluation.robot_state), in a subprocess, the sim in another, on a
DDS domain of the test's own. Watchdog limits widened as in test_record_on_sim.py.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers.lerobot_cli import LSTM, TINY, dataset_args, lerobot_train, pretrained
from helpers.robot_recording import trial_rows
from helpers.ros import checked_sim, cpu_burner, requires_ros, ros_env, running_sim

from lerobot_dvrk.core.schema import FPS, TASK

pytestmark = [requires_ros, pytest.mark.slow]

LIMITS = [
    "--robot.safety.max_data_age_s=2.0",
    "--robot.safety.max_camera_age_s=2.0",
    "--robot.safety.action_timeout_periods=50",
]


def script(name: str) -> str:
    return str(Path(sys.executable).with_name(name))


@pytest.fixture(scope="module")
def policy(synthetic_dataset, tmp_path_factory) -> Path:
    """A dvrk_lstm trained two steps on the synthetic conversion (with its setpoint inputs, the default)."""
    run = tmp_path_factory.mktemp("lstm") / "run"
    tiny = [a for a in TINY if not a.startswith("--wandb")]
    lerobot_train(
        "--policy.device=cpu", *LSTM, *dataset_args(synthetic_dataset), *tiny, "--steps=2",
        f"--output_dir={run}", cwd=run.parent,
    )  # fmt: skip
    return pretrained(run, 2)


def trial_samples(recorded: np.ndarray, trial: np.ndarray) -> list[int]:
    """For each recorded row, the first trial sample equal to it at or after the previous row's."""
    shown, at = [], 0
    for row in recorded:
        equal = np.flatnonzero((trial[at:] == row).all(axis=1))
        assert equal.size, f"row {len(shown)} is no trial sample at or after {at}"
        at += int(equal[0])
        shown.append(at)
    return shown


def rollout(policy: Path, domain: int, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    command = [
        script("lerobot-dvrk"), "rollout", "--", "--robot.type=dvrk", *LIMITS, f"--policy.path={policy}",
        f"--fps={FPS}", "--device=cpu", f"--task={TASK}", "--play_sounds=false", *args,
    ]  # fmt: skip
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout, env=ros_env(domain))


def test_the_policy_drives_the_sim_for_two_recorded_episodes(policy, synthetic_dataset, tmp_path):
    n = len(trial_rows(synthetic_dataset, 0)["timestamp"])
    recording = tmp_path / "rollout_sim"
    # the sim rewinds after a second without commands, and the reset between the episodes is longer:
    # a hiccup of the loop beside the burner does not read as the end of an episode
    with checked_sim(synthetic_dataset, 0, tmp_path, "--restart-after", "1.0") as sim, cpu_burner():
        done = rollout(
            policy,
            sim.domain,
            "--strategy.type=episodic",
            "--strategy.reset_to_initial_position=false",
            "--return_to_initial_position=false",
            f"--dataset.repo_id=local/{recording.name}",
            f"--dataset.root={recording}",
            "--dataset.num_episodes=2",
            f"--dataset.episode_time_s={(n - 0.5) / FPS:.2f}",
            "--dataset.reset_time_s=3",
            f"--dataset.fps={FPS}",
            "--dataset.push_to_hub=false",
            "--dataset.rgb_encoder.vcodec=h264",
            "--dataset.streaming_encoding=true",
            "--dataset.encoder_threads=1",
        )
        assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-4000:]
        episodes_served = len(sim.events("started"))
    assert episodes_served == 2
    imported = tmp_path / "imported"
    command = [script("lerobot-dvrk"), "import-recording", str(recording), str(imported)]
    closed = subprocess.run(command, capture_output=True, text=True)
    assert closed.returncode == 0, closed.stderr[-3000:]
    info = json.loads((imported / "meta" / "info.json").read_text())
    assert info["total_episodes"] == 2
    for episode in (0, 1):
        rows = trial_rows(imported, episode)
        trial = trial_rows(synthetic_dataset, 0)
        # the sim shows the trial's samples in order, one per answered tick: arm 1 and the cameras are
        # the trial's, arm 2 the policy's. A robot that takes, on its second tick, a frame of the wait
        # still queued behind sees a sample twice (sim/timeline.py); none is ever skipped. Arm 1 as the
        # robot read it may be a sample stale where its kinematics reader lagged (a loaded machine): the
        # sample it shows then repeats, and the next frame's is two ahead.
        shown = trial_samples(rows["observation.arm1.pose"], trial["observation.arm1.pose"])
        assert shown[0] == 0 and set(np.diff(shown)) <= {0, 1, 2}, shown
        # LeRobot records the policy's action as the policy gave it, before the robot's limits: what the
        # arm was sent is held to them where the sim received it (`checked_sim`), not here.
        assert np.isfinite(rows["action"]).all()
    command = [
        script("lerobot-dvrk"), "closed-loop", "--rollout", str(imported),
        "--dataset.root", str(synthetic_dataset), "--trial", "1", "--policy.path", str(policy),
        "--out", str(tmp_path / "report"),
    ]  # fmt: skip
    report = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert report.returncode == 0, report.stdout[-2000:] + report.stderr[-3000:]
    figures = json.loads((tmp_path / "report" / "closed_loop.json").read_text())
    assert [row["episode"] for row in figures["closed_loop"]] == [0, 1]
    assert "policy" in figures["offline"]
    print(report.stdout)


def test_returning_to_the_initial_position_on_its_own_is_refused(policy, synthetic_dataset, tmp_path):
    """lerobot-rollout's default teardown sends the observed positions back as an action: refused."""
    with running_sim(synthetic_dataset, 0, tmp_path) as sim:
        done = rollout(policy, sim.domain, "--strategy.type=base", "--duration=1.5")
        goals = sim.events("servo_cp")
    output = done.stdout + done.stderr
    assert done.returncode == 0, output[-4000:]
    assert "Could not return to initial position" in output and "exactly the keys" in output, output[-3000:]
    span = goals[-1]["t"] - goals[0]["t"]
    assert span < 1.5 + 2.5, f"goals for {span:.2f} s: the 3 s return was sent"
