"""lerobot-record with the dvrk robot and the dvrk_mtm teleoperator against the simulated dVRK, as a lab
runs it: the recording gives the trial back, merges with the conversion, trains; Ctrl-C and a sim that
dies mid-episode stop the arm, and what was recorded before stays valid. The recording runs beside a
CPU burner, and every goal the sim received is held to the limits as received (`checked_sim`: within
the cap of the arm, in the box, unit quaternions, the sim's own "0 beyond the cap").

Each run is LeRobot's own console script in a subprocess, the sim in another, on a DDS domain of the
test's own over loopback. LeRobot records an episode for `episode_time_s` of wall time while the sim
plays in step with the robot, so how much of the trial an episode holds depends on the machine's
speed: the tests check the frames recorded, whatever their number. The watchdog's time limits are
widened (LIMITS): on a CI machine whose two cores also encode six videos, a starved stream is not what
these tests are about (`test_robot_limits_on_sim.py` and `test_freshness.py` are).
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers.conversion_checks import psnr
from helpers.lerobot_cli import TINY, pretrained
from helpers.robot_recording import trial_rows
from helpers.ros import checked_sim, cpu_burner, requires_ros, ros_env

from lerobot_dvrk.core.schema import ARM1_POSE, CAMERAS, FPS, TASK, image_key

pytestmark = [requires_ros, pytest.mark.slow]

LIMITS = [
    "--robot.safety.max_data_age_s=1.0",
    "--robot.safety.max_camera_age_s=1.0",
    "--robot.safety.action_timeout_periods=25",
    "--teleop.max_data_age_s=1.0",
]
GOALS_A_SEGMENT = 12
"""Goals of one command's segment at the default rate (500 Hz over 20 ms), and its first."""
MIN_PSNR_DB = 30.0
"""The recorded frames against the conversion's: a second h264 encoding of the same frames."""
ARM2_ATOL_M = 2e-4
"""Arm 2 follows the streamed commands with the fitted lag, not the recorded sample-by-sample steps: how
far it gets within a sample depends on when the goals arrive, within one step cap of the recording."""


def script(name: str) -> str:
    return str(Path(sys.executable).with_name(name))


def long_enough_s(n: int) -> float:
    """An episode time that records the whole trial at a third of 25 Hz or faster (the sim plays in step
    with the robot, then holds the trial's last sample); slower, the episode holds less of it."""
    return max(3 * n / FPS, n / FPS + 4)


def record_args(root: Path, episodes: int, episode_s: float) -> list[str]:
    """lerobot-record as docs/robot.md runs it; the videos encoded when each episode is saved (LeRobot's
    default), which makes the pause between two episodes that the sim rewinds on."""
    return [
        script("lerobot-record"),
        "--robot.type=dvrk",
        "--teleop.type=dvrk_mtm",
        *LIMITS,
        f"--dataset.repo_id=local/{root.name}",
        f"--dataset.root={root}",
        f"--dataset.single_task={TASK}",
        f"--dataset.num_episodes={episodes}",
        f"--dataset.episode_time_s={episode_s:.2f}",
        "--dataset.reset_time_s=0",
        f"--dataset.fps={FPS}",
        "--dataset.push_to_hub=false",
        "--dataset.rgb_encoder.vcodec=h264",
        "--dataset.num_image_writer_threads_per_camera=1",
        "--play_sounds=false",
    ]


def run(args: list[str], domain: int, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout, env=ros_env(domain))


def finish(process: subprocess.Popen, timeout_s: float = 600) -> str:
    """The output of a lerobot-record that was told to stop, once it has exited (saving what it
    recorded takes a while on a loaded machine). One that hangs fails the test with every thread's
    stack, printed by its faulthandler (`ros_env`) on SIGABRT, and is killed."""
    try:
        return process.communicate(timeout=timeout_s)[0]
    except subprocess.TimeoutExpired:
        process.send_signal(signal.SIGABRT)
        try:
            output = process.communicate(timeout=60)[0]
        finally:
            if process.poll() is None:
                process.kill()
                process.wait(timeout=10)
        hung = f"lerobot-record still running {timeout_s:g} s after it was told to stop"
        pytest.fail(f"{hung}:\n{output[-8000:]}")


def import_recording(recording: Path, out: Path) -> Path:
    done = subprocess.run(
        [script("lerobot-dvrk"), "import-recording", str(recording), str(out)], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    return out


def frames(root: Path, episode: int, camera: str, count: int) -> np.ndarray:
    from lerobot_robot_dvrk.sim.trial import load_trial

    return load_trial(root, episode=episode, cameras=(camera,)).frames[camera][:count]


@pytest.fixture(scope="module")
def recorded(synthetic_dataset, tmp_path_factory):
    """Two episodes recorded from the sim serving episode 0 of the synthetic conversion, imported."""
    base = tmp_path_factory.mktemp("record")
    n = len(trial_rows(synthetic_dataset, 0)["timestamp"])
    # rewinds only after a second without commands: a loop's hiccup in the held tail never counts
    with checked_sim(synthetic_dataset, 0, base, "--restart-after", "1.0") as sim, cpu_burner():
        started = time.monotonic()
        done = run(record_args(base / "recording", 2, long_enough_s(n)), sim.domain)
        seconds = time.monotonic() - started
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-4000:]
    print(f"lerobot-record: 2 episodes of {n} samples in {seconds:.1f} s")
    return import_recording(base / "recording", base / "imported"), n


@pytest.mark.parametrize("episode", [0, 1])
def test_the_recording_gives_the_trial_back(recorded, synthetic_dataset, episode):
    imported, n = recorded
    mine, trial = trial_rows(imported, episode), trial_rows(synthetic_dataset, 0)
    k = min(n, len(mine["timestamp"]))  # the whole trial unless the machine ran below a third of 25 Hz
    # the operator's command and arm 1 as the robot knew them at each frame: the trial's values of that
    # frame's sample, or, where the robot's kinematics readers had not yet taken the messages published
    # before the frame (a loaded machine), an earlier sample's; never a later one, and in order
    assert_this_sample_or_an_earlier_one(mine["action"][:k], trial["action"], "action")
    shown = assert_this_sample_or_an_earlier_one(mine[ARM1_POSE][:k], trial[ARM1_POSE], ARM1_POSE)
    # arm 2 against the trial at the sample arm 1 shows
    arm2 = mine["observation.state"][:k]
    np.testing.assert_allclose(arm2, trial["observation.state"][shown], atol=ARM2_ATOL_M)
    valid = mine["observation.setpoint_valid"][:, 0]
    # nothing commanded before the first frame; after it the robot commands every tick (a stall of the
    # loop longer than action_timeout_periods reads as a new start, with the setpoints at the poses)
    assert valid[0] == 0 and valid.mean() > 0.8
    idle = valid == 0
    np.testing.assert_array_equal(mine["observation.arm2.setpoint"][idle], mine["observation.state"][idle])
    # then the sim holds the trial's last sample until the episode's time is up
    held = mine["action"][n:]
    np.testing.assert_array_equal(held, np.repeat(trial["action"][-1:], len(held), axis=0))
    for camera in CAMERAS:
        got, want = frames(imported, episode, camera, k), frames(synthetic_dataset, 0, camera, k)
        worst = min(psnr(a, b) for a, b in zip(got, want, strict=True))
        assert worst >= MIN_PSNR_DB, f"{image_key(camera)}: a frame at {worst:.1f} dB"


def test_the_recording_merges_with_the_conversion_and_trains(recorded, synthetic_dataset, tmp_path):
    imported, _ = recorded
    merged = tmp_path / "merged"
    done = subprocess.run(
        [
            script("lerobot-edit-dataset"),
            "--new_repo_id=local/merged",
            f"--new_root={merged}",
            "--operation.type=merge",
            f"--operation.repo_ids=['local/{synthetic_dataset.name}', 'local/{imported.name}']",
            f"--operation.roots=['{synthetic_dataset}', '{imported}']",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    info = json.loads((merged / "meta" / "info.json").read_text())
    conversion = json.loads((synthetic_dataset / "meta" / "info.json").read_text())
    assert info["total_episodes"] == conversion["total_episodes"] + 2
    command = [script("lerobot-dvrk"), "validate", str(merged)]
    validated = subprocess.run(command, capture_output=True, text=True)
    assert validated.returncode == 0, validated.stdout[-2000:] + validated.stderr[-2000:]
    assert "2 episode(s) without a trial and split" in validated.stderr + validated.stdout
    run_dir = tmp_path / "train"
    trained = subprocess.run(
        [
            script("lerobot-train"),
            "--policy.type=dvrk_lstm",
            "--policy.n_obs_steps=2",
            "--policy.device=cpu",
            "--policy.push_to_hub=false",
            "--dataset.repo_id=local/merged",
            f"--dataset.root={merged}",
            *[a for a in TINY if not a.startswith("--wandb")],
            "--steps=2",
            f"--output_dir={run_dir}",
        ],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=tmp_path,
    )
    assert trained.returncode == 0, trained.stdout[-2000:] + trained.stderr[-3000:]
    pretrained(run_dir, 2)


def test_ctrl_c_stops_the_arm_and_a_dead_sim_keeps_the_episodes_before_it(synthetic_dataset, tmp_path):
    """Ctrl-C mid-episode: the sim receives at most the rest of the segment under way after it. Then the
    sim killed in the second episode of another run: the robot stops and raises, naming one of its own
    streams, and the first episode is kept."""
    n = len(trial_rows(synthetic_dataset, 0)["timestamp"])
    with checked_sim(synthetic_dataset, 0, tmp_path) as sim:
        process = subprocess.Popen(
            record_args(tmp_path / "interrupted", 1, 30.0),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=ros_env(sim.domain),
        )
        deadline = time.monotonic() + 120
        while len(sim.events("servo_cp")) < 50:
            assert process.poll() is None and time.monotonic() < deadline, process.stdout.read()[-3000:]
            time.sleep(0.1)
        interrupted_t = time.monotonic()
        process.send_signal(signal.SIGINT)
        finish(process, 180)  # nothing to save: the episode under way is dropped
        after = [e for e in sim.events("servo_cp") if e["t"] > interrupted_t]
        # by count, at any speed: the goals on their way and the rest of one segment, no further command
        assert len(after) <= GOALS_A_SEGMENT + 1, f"{len(after)} goals after Ctrl-C"
        assert len({e["stamp_ns"] for e in after}) <= 1, "a command after Ctrl-C"

    with checked_sim(synthetic_dataset, 0, tmp_path) as sim:
        process = subprocess.Popen(
            record_args(tmp_path / "killed", 2, (n - 0.5) / FPS),  # the docs' episode time
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=ros_env(sim.domain),
        )
        deadline = time.monotonic() + 300
        # The second episode under way: the sim starts a trial after the first episode was saved (a
        # start counted alone could be the sim rewinding after a pause inside the first episode).
        while not (saved := first_episode_saved_at(tmp_path / "killed")) or not any(
            e["t"] > saved for e in sim.events("started")
        ):
            assert process.poll() is None and time.monotonic() < deadline, process.stdout.read()[-3000:]
            time.sleep(0.05)
        until_goals = len(sim.events("servo_cp")) + 5
        while len(sim.events("servo_cp")) < until_goals:  # the second episode under way
            assert process.poll() is None and time.monotonic() < deadline, process.stdout.read()[-3000:]
            time.sleep(0.05)
        sim.kill()
        output = finish(process)
    assert process.returncode != 0
    # the robot's own watchdog: a camera or a PSM stream (the teleoperator's would be MTMR's)
    stopped = re.search(r"StaleData: (camera p\d_(left|right)|PSM\d/\w+) .*stopped commanding", output)
    assert stopped, output[-3000:]
    imported = import_recording(tmp_path / "killed", tmp_path / "killed_imported")
    command = [script("lerobot-dvrk"), "validate", str(imported)]
    validated = subprocess.run(command, capture_output=True, text=True)
    assert validated.returncode == 0, validated.stdout[-2000:] + validated.stderr[-2000:]
    rows = trial_rows(imported, 0)
    assert json.loads((imported / "meta" / "info.json").read_text())["total_episodes"] == 1
    trial = trial_rows(synthetic_dataset, 0)
    assert_this_sample_or_an_earlier_one(rows["action"], trial["action"], "action")


def first_episode_saved_at(root: Path) -> float | None:
    """When lerobot-record first wrote the dataset's frames (on saving its first episode), on the
    monotonic clock of the sim's events; None before."""
    written = (
        [f.stat().st_mtime for f in (root / "data").rglob("*.parquet")] if (root / "data").is_dir() else []
    )
    return min(written) - (time.time() - time.monotonic()) if written else None


def assert_this_sample_or_an_earlier_one(values: np.ndarray, trial: np.ndarray, key: str) -> np.ndarray:
    """Row i of `values` is exactly one of the trial's rows 0..i, and at or after the row before it
    holds: a reader that lags shows an earlier sample, never a later one; returns the trial row each
    holds."""
    held, at = [], 0
    for i, row in enumerate(values):
        equal = np.flatnonzero(np.all(trial[at : i + 1] == row, axis=1))
        assert equal.size, (key, f"row {i} is none of the trial's rows {at} to {i}", held[-10:])
        at += int(equal[-1])
        held.append(at)
    return np.asarray(held)
