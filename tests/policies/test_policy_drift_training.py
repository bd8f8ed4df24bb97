"""Training against drift (drift_training.py): off-path windows with steer-back labels, setpoint
dropout, change weighting; each applied only while training, each off at 0."""

from __future__ import annotations

import pytest
import torch
from helpers.policy_batches import (
    STATE_STD,
    dataset_stats,
    make_config,
    single_thread,  # noqa: F401 (fixture used by pytestmark)
    training_batch,
)

from lerobot_dvrk.core.lerobot_compat.policies import ACTION, OBS_STATE
from lerobot_dvrk.core.schema import SETPOINT, SETPOINT_VALID
from lerobot_policy_dvrk.configuration_dvrk import DvrkCnnConfig, DvrkLstmConfig
from lerobot_policy_dvrk.drift_training import (
    change_weights,
    drift_training_batch,
    follow_model_errors,
    move_off_path,
)
from lerobot_policy_dvrk.modeling_dvrk import DvrkLstmPolicy
from lerobot_policy_dvrk.pose_codec import PoseCodec

pytestmark = pytest.mark.usefixtures("single_thread")

CAP_M = 2e-4


def codec() -> PoseCodec:
    return PoseCodec("delta", 1e-4, 1e-3, "l2", 1.0, dataset_stats(), CAP_M)


def on_path_batch(config, batch_size: int = 4) -> tuple[dict, torch.Tensor]:
    """A training batch whose recorded command is 0.05 mm from the newest state along y."""
    batch = training_batch(config, batch_size)
    pose = codec()
    raw = pose.state_to_raw(batch[OBS_STATE])
    target = (raw[:, -1] if raw.dim() == 3 else raw).clone()
    target[:, 1] += 5e-5
    batch[ACTION] = pose.action_to_normalized(target)
    return batch, target


def test_off_path_window_moves_arm2_only_and_its_label_steps_back_within_the_cap():
    config = make_config(DvrkLstmConfig, n_obs_steps=3)
    batch, target = on_path_batch(config)
    offset = torch.zeros(4, 3, 3)
    offset[0, :, 0] = 1e-3  # item 0: 1 mm along x over its window; the others stay on the path
    moved, label = move_off_path(batch, target, offset, offset, codec(), CAP_M)

    shift = (moved[OBS_STATE] - batch[OBS_STATE])[..., :3] * torch.tensor(STATE_STD[:3])
    assert torch.allclose(shift[0], torch.tensor([1e-3, 0.0, 0.0]).expand(3, 3), atol=1e-8)
    assert torch.equal(moved[OBS_STATE][1:], batch[OBS_STATE][1:])
    assert torch.allclose(moved[SETPOINT][0, :, 0] - batch[SETPOINT][0, :, 0], torch.full((3,), 1e-3))
    assert torch.equal(moved[ACTION], batch[ACTION])  # the recorded command is kept as it was

    moved_newest = codec().state_to_raw(moved[OBS_STATE])[0, -1, :3]
    step = label[0, :3] - moved_newest
    assert step.norm() == pytest.approx(CAP_M, rel=1e-4)  # the capped step ...
    assert step[0] < -0.95 * CAP_M  # ... back toward the path
    assert torch.equal(label[1:], target[1:])
    assert torch.equal(label[0, 3:], target[0, 3:])


def test_a_small_offset_is_labelled_with_the_recorded_command_itself():
    config = make_config(DvrkCnnConfig)
    batch, target = on_path_batch(config)
    offset = torch.tensor([[5e-5, 0.0, 0.0]]).expand(4, 3)
    _, label = move_off_path(batch, target, offset, offset, codec(), CAP_M)
    assert torch.allclose(label, target, atol=1e-9)  # 0.07 mm away: within the cap, no projection


def test_off_path_windows_follow_the_follow_model_and_keep_the_recorded_disturbance():
    gain = 0.6
    config = make_config(DvrkLstmConfig, n_obs_steps=4)
    batch, target = on_path_batch(config, batch_size=64)
    torch.manual_seed(0)
    arm, command = follow_model_errors(batch[OBS_STATE], 1e-3, 1e-4, gain)
    assert arm.shape == command.shape == (64, 4, 3)
    assert torch.allclose(arm[:, 1:], (1 - gain) * arm[:, :-1] + gain * command[:, 1:], atol=1e-10)
    assert 0.5e-3 < arm[:, 0].std() < 1.5e-3 and 0.5e-4 < command.std() < 1.5e-4

    def disturbance(b):
        """What the window shows the commands do not explain: d_k - d_(k-1) - gain (s_k - d_(k-1))."""
        d = codec().state_to_raw(b[OBS_STATE])[..., :3].double()
        s = b[SETPOINT][..., :3].double()
        return d[:, 1:] - d[:, :-1] - gain * (s[:, 1:] - d[:, :-1])

    moved, _ = move_off_path(batch, target, arm, command, codec(), CAP_M)
    assert (moved[OBS_STATE] - batch[OBS_STATE]).abs().max() > 0.1
    assert torch.allclose(disturbance(moved), disturbance(batch), atol=1e-7)  # float32 positions


def test_setpoint_dropout_shows_the_measured_pose_and_a_zero_flag():
    config = make_config(DvrkLstmConfig, n_obs_steps=3, setpoint_dropout=1.0)
    batch, target = on_path_batch(config)
    dropped, label, weights = drift_training_batch(batch, target, config, codec())
    assert torch.allclose(dropped[SETPOINT], codec().state_to_raw(batch[OBS_STATE]))
    assert torch.equal(dropped[SETPOINT_VALID], torch.zeros_like(batch[SETPOINT_VALID]))
    assert torch.equal(label, target) and weights is None
    assert not torch.equal(batch[SETPOINT], dropped[SETPOINT])  # the caller's batch is left as it was


def test_change_weights_favour_the_items_that_repeating_the_last_step_gets_wrong():
    config = make_config(DvrkLstmConfig, n_obs_steps=3)
    batch, _ = on_path_batch(config, batch_size=2)
    raw = codec().state_to_raw(batch[OBS_STATE])
    last_step = batch[SETPOINT][:, -1, :3] - raw[:, -2, :3]
    target = raw[:, -1].clone()
    target[0, :3] += last_step[0]  # item 0 repeats its last step exactly
    target[1, :3] += last_step[1] + torch.tensor([2e-4, 0.0, 0.0])  # item 1 departs by two steps
    weights = change_weights(batch, target, codec(), 1.0, use_setpoint=True)
    assert weights.mean() == pytest.approx(1.0)
    assert weights[1] / weights[0] == pytest.approx(3.0, rel=1e-4)  # (1 + 2) / (1 + 0)


def test_weighted_pose_loss_weights_each_sample():
    pose = codec()
    target = torch.tensor([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]]).repeat(2, 1)
    predicted = target.clone()
    predicted[0, 0], predicted[1, 0] = 1e-4, 3e-4  # errors of one and three steps
    assert pose.pose_loss(predicted, target)[1]["position_loss"] == pytest.approx(2.0, rel=1e-4)
    weighted = pose.pose_loss(predicted, target, torch.tensor([1.5, 0.5]))[1]["position_loss"]
    assert weighted == pytest.approx((1.5 * 1 + 0.5 * 3) / 2, rel=1e-4)


def lstm_losses(**knobs) -> tuple[float, float]:
    """(training-mode loss, eval-mode loss) of a fresh dvrk_lstm on one batch, seeded alike."""
    config = make_config(DvrkLstmConfig, n_obs_steps=3, kinematic_dropout=0.0, **knobs)
    torch.manual_seed(0)
    policy = DvrkLstmPolicy(config, dataset_stats=dataset_stats())
    batch, _ = on_path_batch(config, batch_size=8)
    torch.manual_seed(1)
    policy.train()
    trained = policy.forward(batch)[0].item()
    policy.eval()
    return trained, policy.forward(batch)[0].item()


@pytest.mark.parametrize(
    "knobs",
    [
        {"drift_offset_m": 1e-3, "drift_prob": 1.0},
        {"drift_command_noise_m": 1e-4, "drift_prob": 1.0},
        {"setpoint_dropout": 1.0},
        {"change_weight": 1.0},
    ],
)
def test_each_knob_changes_the_training_loss_only(knobs):
    plain_train, plain_eval = lstm_losses()
    train, evaluation = lstm_losses(**knobs)
    assert train != pytest.approx(plain_train, rel=1e-3)
    assert evaluation == pytest.approx(plain_eval, rel=1e-6)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"drift_prob": 1.5}, "drift_prob"),
        ({"setpoint_dropout": -0.1}, "setpoint_dropout"),
        ({"drift_offset_m": -1e-3}, "drift_offset_m"),
        ({"change_weight": -1.0}, "change_weight"),
        ({"drift_command_noise_m": -1e-4}, "drift_command_noise_m"),
        ({"follow_gain": 0.0}, "follow_gain"),
        ({"setpoint_dropout": 0.5, "use_setpoint": False, "use_arm1": False}, "needs use_setpoint"),
    ],
)
def test_bad_drift_settings_are_refused(overrides, message):
    with pytest.raises(ValueError, match=message):
        DvrkLstmConfig(device="cpu", **overrides)
