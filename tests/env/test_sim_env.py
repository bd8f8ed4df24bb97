"""`--env.type=dvrk_sim`: recorded trials in closed loop, made and stepped the way lerobot-eval does."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers.lerobot_cli import dataset_args, pretrained, run_script, tiny_args
from helpers.lerobot_policies import relative_act
from packaging.version import Version

from lerobot_dvrk.core.lerobot_compat import LEROBOT_VERSION
from lerobot_dvrk.core.lerobot_compat.envs import EnvConfig, make_vector_env, policy_observation
from lerobot_dvrk.core.schema import ARM1_POSE, SETPOINT, SETPOINT_VALID, STATE, image_key
from lerobot_dvrk.evaluation.closed_loop_controllers import baseline_controller
from lerobot_dvrk.evaluation.closed_loop_runner import run_closed_loop
from lerobot_dvrk.evaluation.replay_data import ReplayDataset
from lerobot_env_dvrk.configuration import SIM_GYM_ID, DvrkSimEnvConfig
from lerobot_policy_dvrk.processor_dvrk import UnpackEnvironmentStateStep

DISCOVERS_ENV_PLUGINS_SINCE = Version("0.6")
NAMED_VECTORS_SINCE = Version("0.7")


def config(synthetic_dataset, tmp_path, **kwargs) -> DvrkSimEnvConfig:
    return DvrkSimEnvConfig(
        dataset_root=str(synthetic_dataset),
        cameras=["p2_left"],
        metrics_path=str(tmp_path / "m.jsonl"),
        **kwargs,
    )


def drive(vec, choose_action, seed):
    """One episode; each step's action `choose_action(observation, t)` for the observation as a dvrk
    policy gets it (packed vectors unpacked). Returns the last step's info (LeRobot 0.7's vector env
    keeps only its `metrics` and `is_success`), the observations, the infos."""
    observation, _ = vec.reset(seed=[seed])
    observations, infos = [], []
    while True:
        seen = UnpackEnvironmentStateStep().observation(policy_observation(vec, observation))
        observations.append({k: v[0].numpy().copy() for k, v in seen.items() if hasattr(v, "numpy")})
        action = choose_action(observations[-1], len(observations) - 1)
        observation, _, terminated, truncated, info = vec.step(np.asarray(action, np.float32)[None])
        infos.append(info)
        if terminated[0] or truncated[0]:
            assert terminated[0], f"truncated after {len(observations)} steps"
            return info.get("final_info", info), observations, infos


def test_config_is_a_registered_env_choice():
    assert EnvConfig.get_choice_class("dvrk_sim") is DvrkSimEnvConfig
    cfg = DvrkSimEnvConfig(dataset_root="x", cameras=["p1_left"])
    assert cfg.gym_id == SIM_GYM_ID and cfg.gym_kwargs["baselines"] is True
    assert cfg.features_map["agent_pos"] == "observation.state"


def test_the_recorded_commands_give_the_recorded_path_back_and_beat_hold(synthetic_dataset, tmp_path):
    vec = make_vector_env(config(synthetic_dataset, tmp_path, episodes="2,3"))
    episode = ReplayDataset(synthetic_dataset).load(3)
    final, observations, _ = drive(vec, lambda obs, t: episode.commands[t], seed=1001)  # 1001 % 2: trial 3
    metrics = final["metrics"]
    assert metrics["trial"][0] == 3 and len(observations) == len(episode)
    assert metrics["policy/distance_max_mm"][0] < 1e-3  # float32 actions
    states = np.array([o[STATE] for o in observations])
    np.testing.assert_allclose(states, episode.vectors[STATE], rtol=0, atol=1e-6)
    assert metrics["hold/distance_mean_mm"][0] > 0.5 and bool(final["is_success"][0])
    line = json.loads((tmp_path / "m.jsonl").read_text().splitlines()[0])
    assert line["trial"] == 3 and line["beats_hold"] is True
    vec.close()


def test_each_step_goes_through_the_robots_guard(synthetic_dataset, tmp_path):
    """Half a millimetre ahead along x: shortened to the 0.2 mm limit, and what was sent comes back as
    arm 2's setpoint; arm 1 and the frames replay the trial whatever arm 2 does."""
    vec = make_vector_env(config(synthetic_dataset, tmp_path, episodes="2", baselines=False))
    episode = ReplayDataset(synthetic_dataset).load(2)
    frames = episode.iter_frames(image_key("p2_left"))

    def ahead(obs, t):
        command = obs[STATE].astype(np.float64)
        command[0] += 0.5e-3
        return command

    final, observations, _ = drive(vec, ahead, seed=0)
    assert observations[0][SETPOINT_VALID][0] == 0.0
    for t in (1, 2, len(observations) - 1):
        obs, before = observations[t], observations[t - 1]
        assert obs[SETPOINT_VALID][0] == 1.0
        sent = before[STATE][0] + 2e-4
        assert obs[SETPOINT][0] == pytest.approx(sent, abs=1e-7)
        np.testing.assert_array_equal(obs[ARM1_POSE], episode.vectors[ARM1_POSE][t])
    image = observations[1][image_key("p2_left")]
    next(frames)
    np.testing.assert_array_equal((image * 255).round().astype(np.uint8).transpose(1, 2, 0), next(frames))
    assert final["metrics"]["policy/shortened"][0] == len(episode)
    assert final["metrics"]["policy/refused"][0] == 0
    assert "hold/distance_mean_mm" not in final["metrics"]
    vec.close()


def test_the_env_is_deterministic_and_agrees_with_the_in_process_loop(synthetic_dataset, tmp_path):
    vec = make_vector_env(config(synthetic_dataset, tmp_path, episodes="4", baselines=False))
    runs = [drive(vec, lambda obs, t: obs[STATE], seed=0) for _ in range(2)]
    first, second = ([o[STATE] for o in run[1]] for run in runs)
    np.testing.assert_array_equal(np.array(first), np.array(second))
    hold = run_closed_loop(baseline_controller("hold"), synthetic_dataset, 4).metrics
    assert runs[0][0]["metrics"]["policy/distance_mean_mm"][0] == pytest.approx(
        hold["distance_mean_mm"], rel=1e-5
    )
    vec.close()


@pytest.mark.slow
@pytest.mark.every_release
def test_lerobot_eval_runs_a_checkpoint_in_closed_loop(lstm_checkpoint, synthetic_dataset, tmp_path):
    """`lerobot-eval --env.type=dvrk_sim` as a user runs it: per-episode closed-loop metrics, beside hold."""
    metrics = tmp_path / "episodes.jsonl"
    args = [f"--policy.path={lstm_checkpoint}", "--policy.device=cpu", "--env.type=dvrk_sim"]
    args += [f"--env.dataset_root={synthetic_dataset}", "--env.episodes=3,4", f"--env.metrics_path={metrics}"]
    args += ["--eval.n_episodes=2", "--eval.batch_size=1", f"--output_dir={tmp_path / 'eval'}"]
    if LEROBOT_VERSION < DISCOVERS_ENV_PLUGINS_SINCE:
        args.append("--env.discover_packages_path=lerobot_env_dvrk")
    run_script(Path(sys.executable).with_name("lerobot-eval"), *args, cwd=tmp_path)
    info = json.loads((tmp_path / "eval" / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 2
    episodes = [json.loads(line) for line in metrics.read_text().splitlines()]
    assert sorted(e["trial"] for e in episodes) == [3, 4]
    for episode in episodes:
        assert episode["metrics"]["recorded"]["distance_max_mm"] < 1e-4
        assert episode["metrics"]["policy"]["n_steps"] == ReplayDataset(synthetic_dataset).length(
            episode["trial"]
        )
    if LEROBOT_VERSION >= NAMED_VECTORS_SINCE:  # lerobot-eval keeps the env's episode metrics itself
        recorded = [e["metrics"] for task in info["per_task"] for e in task["metrics"]["per_episode"]]
        assert sorted(r["trial"] for r in recorded) == [3, 4]
        assert all("policy/distance_mean_mm" in r and "hold/distance_mean_mm" in r for r in recorded)


@pytest.mark.skipif(Version("0.6") > LEROBOT_VERSION, reason="relative actions from LeRobot 0.6 on")
def test_lerobot_eval_runs_a_relative_act_in_closed_loop(synthetic_dataset, tmp_path):
    """LeRobot's ACT trained on motions from the measured pose (setpoint as extra state), stepped by
    lerobot-eval through the guard to the simulated arm: a new chunk every step before LeRobot 0.7, two
    served from one anchor from 0.7 on (lerobot-eval holds it)."""
    n_action_steps = 2 if LEROBOT_VERSION >= NAMED_VECTORS_SINCE else 1
    run = tmp_path / "act"
    tiny = [a for a in tiny_args() if not a.startswith("--policy.image_size")]
    act = relative_act(f"--extra-state={SETPOINT}", chunk_size=4)
    train = [*act, f"--policy.n_action_steps={n_action_steps}", "--policy.device=cpu", *tiny]
    run_script(
        sys.executable,
        *train,
        *dataset_args(synthetic_dataset),
        "--steps=1",
        f"--output_dir={run}",
        cwd=tmp_path,
    )
    metrics = tmp_path / "episodes.jsonl"
    args = [f"--policy.path={pretrained(run, 1)}", "--policy.device=cpu", "--env.type=dvrk_sim"]
    args += [f"--env.dataset_root={synthetic_dataset}", "--env.episodes=4", f"--env.metrics_path={metrics}"]
    args += [
        "--env.cameras=[p2_left]",
        f"--env.extra_state=[{SETPOINT}]",
        "--eval.n_episodes=1",
        "--eval.batch_size=1",
    ]
    args.append(f"--output_dir={tmp_path / 'eval'}")
    run_script(Path(sys.executable).with_name("lerobot-eval"), *args, cwd=tmp_path)
    (episode,) = [json.loads(line) for line in metrics.read_text().splitlines()]
    policy = episode["metrics"]["policy"]
    assert episode["trial"] == 4 and policy["n_steps"] == ReplayDataset(synthetic_dataset).length(4)
    assert policy["refused"] == 0 and 0 < policy["AvgPE_mm"] < 5  # motions from the pose: millimetres at most
