"""Training on the converted synthetic dataset: lerobot-train end to end, and learning beyond "hold"."""

from __future__ import annotations

import pytest
import torch
from helpers.lerobot_cli import REPO_ID, dataset_args, lerobot_train, pretrained, train_tiny
from helpers.policy_batches import (
    load_episodes,
    position_error_mm,
    rollout,
    single_thread,  # noqa: F401 (fixture used by pytestmark)
    train_in_memory,
)

from lerobot_dvrk.core.lerobot_compat.datasets import LeRobotDataset
from lerobot_dvrk.core.lerobot_compat.runtime import (
    get_policy_class,
    make_policy,
    make_pre_post_processors,
)
from lerobot_dvrk.core.lerobot_compat.tracking import TRACKER_OFF_ARGS
from lerobot_dvrk.core.schema import SETPOINT, STATE
from lerobot_dvrk.evaluation.baselines import repeat_last_step
from lerobot_policy_dvrk.configuration_dvrk import DvrkGruConfig
from lerobot_policy_dvrk.modeling_dvrk import DvrkCnnPolicy, DvrkLstmPolicy
from lerobot_policy_dvrk.processor_dvrk import make_dvrk_pre_post_processors

pytestmark = pytest.mark.usefixtures("single_thread")


def parameters(policy) -> dict[str, torch.Tensor]:
    return {name: p.detach().clone() for name, p in policy.named_parameters()}


@pytest.mark.slow
def test_lerobot_train_cnn_writes_a_checkpoint_that_reloads_and_acts(synthetic_dataset, tmp_path):
    checkpoint = train_tiny(synthetic_dataset, tmp_path / "cnn", "--policy.type=dvrk_cnn")
    policy = DvrkCnnPolicy.from_pretrained(checkpoint)
    assert policy.config.encoder == "small_cnn" and policy.config.resolved_image_size == 32
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(checkpoint))
    item = LeRobotDataset(REPO_ID, root=synthetic_dataset)[0]
    action = post(policy.select_action(pre(item)))[0]
    assert torch.isfinite(action).all()
    assert (action[:3] - item[STATE][:3]).norm() < 1e-3  # two steps from "hold": within a millimetre
    assert action[3:].norm() == pytest.approx(1.0, abs=1e-5)


@pytest.mark.slow
def test_lerobot_train_lstm_then_fine_tune_from_policy_path(lstm_checkpoint, synthetic_dataset, tmp_path):
    checkpoint = lstm_checkpoint
    tuned = tmp_path / "tuned"
    first = DvrkLstmPolicy.from_pretrained(checkpoint)
    assert first.config.n_obs_steps == 2 and first.config.use_setpoint
    assert SETPOINT in first.config.input_features

    lerobot_train(
        f"--policy.path={checkpoint}",
        *dataset_args(synthetic_dataset),
        "--batch_size=2",
        "--num_workers=0",
        *TRACKER_OFF_ARGS,
        "--steps=1",
        f"--output_dir={tuned}",
        cwd=tmp_path,
    )
    _assert_one_adam_step_apart(
        parameters(first),
        parameters(DvrkLstmPolicy.from_pretrained(pretrained(tuned, 1))),
        first.config.optimizer_lr,
    )


@pytest.mark.slow
@pytest.mark.parametrize("policy_type,layer", [("dvrk_rnn", torch.nn.RNN), ("dvrk_gru", torch.nn.GRU)])
def test_lerobot_train_the_other_recurrent_types(policy_type, layer, synthetic_dataset, tmp_path):
    """`lerobot-train --policy.type=dvrk_rnn` / `dvrk_gru` with no plugin flag (cnn and lstm: above)."""
    run = tmp_path / policy_type
    checkpoint = train_tiny(synthetic_dataset, run, f"--policy.type={policy_type}", steps=1)
    policy = get_policy_class(policy_type).from_pretrained(checkpoint)
    assert policy.config.type == policy_type
    assert all(type(recurrent) is layer for recurrent in policy.recurrent.layers)


def _assert_one_adam_step_apart(before: dict, after: dict, lr: float) -> None:
    """One Adam step moves every weight by at most about lr: the run continued from the checkpoint
    instead of starting from a new initialisation."""
    assert before.keys() == after.keys()
    largest = max((after[k] - before[k]).abs().max().item() for k in before)
    assert 0 < largest <= lr * 1.01


def _held_out_errors(dataset, config, steps: int) -> tuple[float, float]:
    """(policy, repeat-last-step) mean position error (mm) on the last episode after training in
    memory on the others, rolled out through the processors and select_action as at deployment."""
    episodes = load_episodes(dataset, ["p1_left"])
    train, held_out = episodes[:-1], episodes[-1]
    torch.manual_seed(0)
    policy = make_policy(config, ds_meta=dataset.meta)
    pre, post = make_dvrk_pre_post_processors(config, dataset.meta.stats)
    losses = train_in_memory(policy, pre, train, steps=steps, batch_size=16)
    assert sum(losses[-10:]) < sum(losses[:10])
    policy.eval()
    model = position_error_mm(rollout(policy, pre, post, held_out), held_out)
    states, setpoints = (held_out.vectors[k].double().numpy() for k in (STATE, SETPOINT))
    baseline = position_error_mm(torch.from_numpy(repeat_last_step(states, setpoints)), held_out)
    return model, baseline


@pytest.mark.slow
def test_a_setpoint_reading_policy_beats_repeating_the_last_step_on_held_out_episodes(synthetic_dataset):
    """On the synthetic trials the arm lags its setpoint as the real one does, so the last commanded
    step is a strong but imperfect guess of the next; a short training learns to correct it."""
    config = DvrkGruConfig(device="cpu", image_size=32, cameras=["p1_left"], n_obs_steps=3)
    model, baseline = _held_out_errors(LeRobotDataset(REPO_ID, root=synthetic_dataset), config, steps=150)
    assert model < 0.8 * baseline, f"policy {model:.4f} mm vs repeat last step {baseline:.4f} mm"


@pytest.mark.slow
def test_without_the_setpoint_a_short_training_still_beats_holding_the_pose(synthetic_dataset):
    config = DvrkGruConfig(
        device="cpu", image_size=32, cameras=["p1_left"], n_obs_steps=3, use_setpoint=False, use_arm1=False
    )
    dataset = LeRobotDataset(REPO_ID, root=synthetic_dataset)
    episode = load_episodes(dataset, ["p1_left"])[-1]
    model, _ = _held_out_errors(dataset, config, steps=60)
    hold = position_error_mm(episode.vectors[STATE], episode)
    assert model < 0.8 * hold, f"policy {model:.4f} mm vs hold {hold:.4f} mm"
