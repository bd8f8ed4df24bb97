"""LeRobot's own ACT and Diffusion Policy on the synthetic conversion: a few steps of lerobot-train,
absolute (plain lerobot-train, its own options) and relative (lerobot_dvrk.training.processor_train),
then scored offline by `lerobot-dvrk evaluate`'s rollout beside the baselines and in closed loop on the
simulated dVRK, chunks served as LeRobot serves them. Tiny models (ACT's transformer and Diffusion's
U-Net a few channels wide, 48x60 frames).
"""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from helpers.lerobot_cli import REPO_ID, dataset_args, lerobot_train, pretrained, run_script, tiny_args
from helpers.lerobot_policies import TINY_DIFFUSION
from packaging.version import Version

from lerobot_dvrk.core.lerobot_compat import LEROBOT_VERSION
from lerobot_dvrk.core.schema import SETPOINT, STATE, image_key
from lerobot_dvrk.evaluation.closed_loop_controllers import PolicyController
from lerobot_dvrk.evaluation.closed_loop_runner import run_closed_loop
from lerobot_dvrk.evaluation.evaluate import evaluate_policy
from lerobot_dvrk.evaluation.predictions import POLICY
from lerobot_dvrk.evaluation.replay_data import ReplayDataset
from lerobot_dvrk.training.processor_train import ENV_STATE, input_features
from lerobot_robot_dvrk.safety import CommandGuard, DvrkSafetyConfig

pytestmark = [
    pytest.mark.slow,
    pytest.mark.every_release,
    pytest.mark.skipif(
        Version("0.6") > LEROBOT_VERSION, reason="ACT/Diffusion here from LeRobot 0.6 on (docs/policies.md)"
    ),
]

STEPS = 2
CAMERA = "p2_left"
N_ACTION_STEPS = 4
POLICIES = {
    "act": [
        "--policy.type=act",
        "--policy.pretrained_backbone_weights=null",
        "--policy.dim_model=32",
        "--policy.n_heads=2",
        "--policy.dim_feedforward=64",
        "--policy.n_encoder_layers=1",
        "--policy.n_decoder_layers=1",
        "--policy.chunk_size=8",
        f"--policy.n_action_steps={N_ACTION_STEPS}",
    ],
    "diffusion": [
        *TINY_DIFFUSION,
        "--policy.horizon=8",
        f"--policy.n_action_steps={N_ACTION_STEPS}",
        "--policy.drop_n_last_frames=3",
    ],
}
SIZE = (48, 60)
TRIAL = 4


def tiny(policy: str) -> list[str]:
    # lerobot-train's --log_freq=1 etc.; `--policy.image_size` of the dvrk policies is theirs only
    return [a for a in tiny_args() if not a.startswith("--policy.image_size")] + POLICIES[policy]


def train(policy: str, relative: str | None, root: Path, run: Path) -> Path:
    args = [
        "--policy.device=cpu",
        *tiny(policy),
        *dataset_args(root),
        f"--steps={STEPS}",
        f"--output_dir={run}",
    ]
    if relative is None:  # plain lerobot-train, with LeRobot's own options for cameras and size
        features = input_features(root, [CAMERA], SIZE if policy == "diffusion" else None, [])
        args.append(f"--policy.input_features={json.dumps(features)}")
        if policy == "diffusion":
            args.append(f"--policy.resize_shape=[{SIZE[0]},{SIZE[1]}]")
        lerobot_train(*args, cwd=run.parent)
    else:  # ACT resized by a processor step, Diffusion by its own option
        size = ["--resize", f"{SIZE[0]},{SIZE[1]}"] if policy == "act" else []
        if policy == "diffusion":
            args.append(f"--policy.resize_shape=[{SIZE[0]},{SIZE[1]}]")
        extra = ["--cameras", CAMERA, *size, "--extra-state", SETPOINT]
        module = ["-m", "lerobot_dvrk.training.processor_train", *extra, "--relative-actions", relative, "--"]
        run_script(sys.executable, *module, *args, cwd=run.parent)
    return pretrained(run, STEPS)


@pytest.fixture(scope="module")
def checkpoints(synthetic_dataset, tmp_path_factory):
    made: dict[tuple[str, str | None], Path] = {}

    def get(policy: str, relative: str | None) -> Path:
        if (policy, relative) not in made:
            run = tmp_path_factory.mktemp(f"{policy}_{relative or 'absolute'}") / "run"
            made[policy, relative] = train(policy, relative, synthetic_dataset, run)
        return made[policy, relative]

    return get


@pytest.fixture(scope="module")
def replay(synthetic_dataset) -> ReplayDataset:
    return ReplayDataset(synthetic_dataset, repo_id=REPO_ID)


def registry_names(checkpoint: Path, pipeline: str) -> list[str]:
    return [s["registry_name"] for s in json.loads((checkpoint / f"{pipeline}.json").read_text())["steps"]]


@pytest.mark.parametrize("policy", ["act", "diffusion"])
def test_plain_lerobot_train_reads_the_chosen_camera_and_is_scored_offline(policy, checkpoints, replay):
    checkpoint = checkpoints(policy, None)
    config = json.loads((checkpoint / "config.json").read_text())
    assert config["type"] == policy
    assert set(config["input_features"]) == {STATE, image_key(CAMERA)}
    report, episodes = evaluate_policy(checkpoint, replay, [TRIAL], [None])
    (episode,) = episodes
    assert episode.predictions[POLICY].shape == (replay.length(TRIAL), 7)
    assert np.isfinite(episode.predictions[POLICY]).all()
    assert report["policy"]["type"] == policy and not report["policy"]["sees_setpoint"]
    assert {"policy", "hold", "constant_velocity"} <= set(report["overall"])


@pytest.mark.parametrize("policy,frame", [("act", "tool"), ("diffusion", "base")])
def test_a_relative_policy_trains_and_acts_from_the_measured_pose(policy, frame, checkpoints, replay):
    checkpoint = checkpoints(policy, frame)
    pre, post = (registry_names(checkpoint, f"policy_{p}processor") for p in ("pre", "post"))
    assert pre[-2:] == ["dvrk_relative_pose_actions", "normalizer_processor"] and "dvrk_extra_state" in pre
    assert ("image_crop_resize_processor" in pre) == (policy == "act")
    assert post[:2] == ["unnormalizer_processor", "dvrk_absolute_pose_actions"]
    features = json.loads((checkpoint / "config.json").read_text())["input_features"]
    assert set(features) == {STATE, image_key(CAMERA), ENV_STATE} and features[ENV_STATE]["shape"] == [7]

    report, (episode,) = evaluate_policy(checkpoint, replay, [TRIAL], [None])
    assert report["policy"]["sees_setpoint"]  # through its extra state: held to repeat-last-step too
    assert "repeat_last_step" in report["baselines_compared"]
    if policy == "act":
        # Two steps of regression from the motions' statistics: small motions from the measured pose,
        # each a command the robot's guard sends (shortened perhaps, never refused). A two-step
        # Diffusion samples motions from noise over the whole range of its chunks' motions.
        guard = CommandGuard(DvrkSafetyConfig())
        for command, measured in zip(episode.predictions[POLICY], episode.states, strict=True):
            guard.check(command, measured)
    np.testing.assert_allclose(np.linalg.norm(episode.predictions[POLICY][:, 3:], axis=1), 1.0, atol=1e-6)


def test_a_relative_act_serves_each_chunk_from_the_pose_it_was_predicted_at(checkpoints, replay, monkeypatch):
    """The first chunk's n_action_steps commands are its motions from the pose at t = 0: moving the
    recorded poses of the steps it serves after t = 0 by a millimetre changes none of them."""
    checkpoint = checkpoints("act", "tool")
    _, (episode,) = evaluate_policy(checkpoint, replay, [TRIAL], [None])
    recorded = replay.load(TRIAL)
    state = recorded.vectors[STATE].copy()
    state[1:N_ACTION_STEPS, :3] += 1e-3
    monkeypatch.setitem(replay._loaded, TRIAL, replace(recorded, vectors={**recorded.vectors, STATE: state}))
    _, (moved,) = evaluate_policy(checkpoint, replay, [TRIAL], [None])
    served = slice(0, N_ACTION_STEPS)
    np.testing.assert_allclose(
        moved.predictions[POLICY][served], episode.predictions[POLICY][served], atol=1e-9
    )


@pytest.mark.parametrize(
    "policy,relative", [("act", None), ("act", "tool"), ("diffusion", None), ("diffusion", "base")]
)
def test_act_and_diffusion_drive_the_simulated_arm_over_a_whole_trial(policy, relative, checkpoints, replay):
    """In closed loop (the runner of `lerobot-dvrk closed-loop`), each command through the robot's guard.
    An absolute ACT's first chunk is its offline one (both see the recorded pose and frame at t = 0; a
    policy reading the setpoint sees none yet in the loop), and ACT's loop is deterministic."""
    checkpoint = checkpoints(policy, relative)
    result = run_closed_loop(PolicyController.from_pretrained(checkpoint), replay, TRIAL)
    assert result.metrics["n_steps"] == replay.length(TRIAL)
    assert np.isfinite(result.commands).all() and np.isfinite(result.states).all()
    if relative == "tool":  # small motions from the measured pose: shortened perhaps, never refused
        assert result.metrics["refused"] == 0
    if policy == "act":  # Diffusion samples each chunk from noise: two runs differ
        again = run_closed_loop(PolicyController.from_pretrained(checkpoint), replay, TRIAL)
        np.testing.assert_array_equal(again.commands, result.commands)
    if policy == "act" and relative is None:
        _, (episode,) = evaluate_policy(checkpoint, replay, [TRIAL], [None])
        served = slice(0, N_ACTION_STEPS)
        np.testing.assert_allclose(result.commands[served], episode.predictions[POLICY][served], atol=1e-6)
