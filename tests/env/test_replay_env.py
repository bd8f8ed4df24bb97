"""`--env.type=dvrk_replay`: the LeRobot EnvConfig plugin, made and stepped the way lerobot-eval does."""

from __future__ import annotations

import json

import numpy as np
import pytest
from packaging.version import Version

from lerobot_dvrk.core.lerobot_compat import LEROBOT_VERSION
from lerobot_dvrk.core.lerobot_compat.envs import EnvConfig, make_vector_env, policy_observation
from lerobot_dvrk.core.schema import (
    ARM1_POSE,
    ARM1_SETPOINT,
    SETPOINT,
    SETPOINT_VALID,
    STATE,
    calibration_pose_key,
    image_key,
)
from lerobot_dvrk.evaluation.replay_data import ReplayDataset
from lerobot_env_dvrk.configuration import GYM_ID, DvrkReplayEnvConfig
from lerobot_policy_dvrk.processor_dvrk import UnpackEnvironmentStateStep

NAMED_VECTORS_SINCE = Version("0.7")
"""LeRobot 0.7's env layer forwards every observation of an env: the env then serves each recorded
vector under its own name; before, the setpoints come packed in `observation.environment_state`."""


def config(synthetic_dataset, tmp_path, **kwargs) -> DvrkReplayEnvConfig:
    return DvrkReplayEnvConfig(
        dataset_root=str(synthetic_dataset),
        cameras=["p2_left"],
        metrics_path=str(tmp_path / "m.jsonl"),
        **kwargs,
    )


def replay(vec, choose_action, seed):
    """One episode through the vector env, each step's action `choose_action(observation, t)` for the
    observation as the policy gets it; returns the info of the episode's last step and its length."""
    observation, _ = vec.reset(seed=[seed])
    steps = 0
    while True:
        action = choose_action(policy_observation(vec, observation), steps)
        observation, _, terminated, truncated, info = vec.step(action)
        steps += 1
        if terminated[0] or truncated[0]:
            # a trial ends by itself (LeRobot 0.7 also flags truncated a last step at the step limit)
            assert terminated[0], f"truncated after {steps} steps"
            # LeRobot < 0.7's gym vector env: under final_info; 0.7's: the step's own info
            return info.get("final_info", info), steps


def test_config_is_a_registered_env_choice_with_lerobot_feature_names():
    assert EnvConfig.get_choice_class("dvrk_replay") is DvrkReplayEnvConfig
    cfg = DvrkReplayEnvConfig(dataset_root="x", cameras=["p1_left", "p3_right"])
    assert cfg.features_map["pixels/p3_right"] == "observation.images.p3_right"
    assert cfg.features_map["agent_pos"] == "observation.state"
    assert cfg.features["action"].shape == (7,)
    assert cfg.gym_id == GYM_ID and GYM_ID.split("/")[0] == "lerobot_env_dvrk"  # the package registers it
    with pytest.raises(ValueError, match="unknown camera"):
        DvrkReplayEnvConfig(dataset_root="x", cameras=["p4_left"])


def test_recorded_commands_score_zero_and_beat_the_baselines(synthetic_dataset, tmp_path):
    vec = make_vector_env(config(synthetic_dataset, tmp_path, episodes="2,3"))
    commands = ReplayDataset(synthetic_dataset).load(3).commands

    final, steps = replay(vec, lambda obs, t: commands[t][None].astype(np.float32), seed=1001)  # 1001 % 2 = 1
    metrics = final["metrics"]
    assert metrics["trial"][0] == 3 and steps == len(commands)  # the second trial listed
    assert metrics["policy/AvgPE_mm"][0] < 1e-3  # float32 round trip only
    assert metrics["hold/AvgPE_mm"][0] > 0.05  # the synthetic arm moves ~0.13 mm a step
    assert bool(final["is_success"][0])
    line = json.loads((tmp_path / "m.jsonl").read_text().splitlines()[0])
    assert line["trial"] == 3 and line["metrics"]["policy"]["AvgPE_mm"] == pytest.approx(
        metrics["policy/AvgPE_mm"][0], rel=1e-6
    )
    vec.close()


def test_holding_the_state_is_scored_exactly_as_the_hold_baseline(synthetic_dataset, tmp_path):
    vec = make_vector_env(config(synthetic_dataset, tmp_path, episodes="4"))
    final, _ = replay(vec, lambda obs, t: obs[STATE].numpy(), seed=0)
    metrics = final["metrics"]
    assert metrics["policy/AvgPE_mm"][0] == pytest.approx(metrics["hold/AvgPE_mm"][0], rel=1e-5)
    assert metrics["policy/MaxPE_mm"][0] == pytest.approx(metrics["hold/MaxPE_mm"][0], rel=1e-5)
    assert not bool(final["is_success"][0])
    vec.close()


def test_the_policy_gets_each_step_under_the_datasets_keys(synthetic_dataset, tmp_path):
    """After the dvrk policies' first steps (which unpack a packed environment_state), the observation
    of step t holds the recorded frame and vectors of t under the keys a dataset item has."""
    vec = make_vector_env(config(synthetic_dataset, tmp_path, episodes="2"))
    episode = ReplayDataset(synthetic_dataset).load(2)
    frames = episode.iter_frames(image_key("p2_left"))
    observation, _ = vec.reset(seed=[0])
    keys = (STATE, SETPOINT, SETPOINT_VALID, ARM1_POSE, ARM1_SETPOINT)
    for t in range(3):
        obs = UnpackEnvironmentStateStep().observation(policy_observation(vec, observation))
        for key in keys:
            np.testing.assert_array_equal(obs[key][0].numpy(), episode.vectors[key][t], err_msg=key)
        image = obs[image_key("p2_left")][0]
        assert tuple(image.shape) == (3, 244, 310)
        np.testing.assert_array_equal((image * 255).round().byte().permute(1, 2, 0).numpy(), next(frames))
        observation, *_ = vec.step(episode.commands[t][None].astype(np.float32))
    calibration = calibration_pose_key("arm2")
    if LEROBOT_VERSION >= NAMED_VECTORS_SINCE:  # every recorded vector, a calibrated policy's too
        assert calibration in obs and "observation.environment_state" not in obs
        np.testing.assert_array_equal(obs[calibration][0].numpy(), episode.vectors[calibration][2])
    else:
        assert calibration not in obs
    vec.close()


@pytest.mark.slow
@pytest.mark.every_release
def test_two_trials_step_side_by_side_in_worker_processes(synthetic_dataset, tmp_path):
    """lerobot-eval's `--eval.batch_size=2` with its asynchronous envs: each worker process makes the
    env from the gym id alone."""
    vec = make_vector_env(config(synthetic_dataset, tmp_path, episodes="3,4"), n_envs=2, use_async_envs=True)
    data = ReplayDataset(synthetic_dataset)
    lengths = {trial: data.length(trial) for trial in (3, 4)}
    observation, _ = vec.reset(seed=[0, 1])
    done = np.zeros(2, dtype=bool)
    for _ in range(max(lengths.values())):
        observation, _, terminated, truncated, _ = vec.step(
            policy_observation(vec, observation)[STATE].numpy()
        )
        done |= terminated | truncated
    assert done.all()
    vec.close()
    trials = sorted(json.loads(line)["trial"] for line in (tmp_path / "m.jsonl").read_text().splitlines())
    assert trials == [3, 4]
