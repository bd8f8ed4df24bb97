"""LeRobot finds the four policies in a fresh process; a saved policy reloads there bit-identically."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
import torch
from helpers.policy_batches import (
    dataset_stats,
    make_config,
    observation,
    single_thread,  # noqa: F401 (fixture used by pytestmark)
)

from lerobot_dvrk.core.schema import (
    ACTION,
    ARM1_POSE,
    ARM1_SETPOINT,
    CAMERAS,
    SETPOINT,
    SETPOINT_VALID,
    STATE,
    image_key,
)
from lerobot_policy_dvrk.configuration_dvrk import DvrkCnnConfig, DvrkLstmConfig
from lerobot_policy_dvrk.modeling_dvrk import DvrkCnnPolicy, DvrkLstmPolicy
from lerobot_policy_dvrk.processor_dvrk import make_dvrk_pre_post_processors

pytestmark = pytest.mark.usefixtures("single_thread")

TYPES = ["dvrk_cnn", "dvrk_rnn", "dvrk_gru", "dvrk_lstm"]


FRESH_PROCESS = """
import json, sys
import torch
from lerobot_dvrk.core.lerobot_compat.policies import PreTrainedConfig
from lerobot_dvrk.core.lerobot_compat.runtime import (
    get_policy_class, make_policy_config, make_pre_post_processors, register_plugins,
)

assert "lerobot_policy_dvrk" not in sys.modules
register_plugins()  # what lerobot-train / lerobot-eval call at start-up
found = {}
for name in %(types)r:
    config = make_policy_config(name, device="cpu")
    pre, post = make_pre_post_processors(config)
    steps = [type(step).__name__ for step in pre.steps + post.steps]
    found[name] = [PreTrainedConfig.get_choice_class(name).__name__, get_policy_class(name).__name__, steps]
json.dump(found, open("found.json", "w"))

frames = torch.load("frames.pt")
actions = {}
for name in %(saved)r:
    config = PreTrainedConfig.from_pretrained(name)
    policy = get_policy_class(config.type).from_pretrained(name)
    pre, post = make_pre_post_processors(config, pretrained_path=name)
    policy.reset()
    with torch.no_grad():
        actions[name] = torch.stack([post(policy.select_action(pre(dict(f))))[0] for f in frames])
torch.save(actions, "actions.pt")
"""


def raw_observation(seed: int) -> dict[str, torch.Tensor]:
    """One unbatched frame in dataset units, as an evaluation loop hands it to the pre-processor."""
    frame = {key: value[0] for key, value in observation(1, seed=seed).items()}
    stats = dataset_stats()[STATE]
    frame[STATE] = frame[STATE] * (stats["std"] + 1e-8) + stats["mean"]
    return frame


@pytest.fixture(scope="module")
def fresh_process(tmp_path_factory):
    """Save two policies with their processors and step them here; then, in one new interpreter
    (nothing of this process imported), let LeRobot discover the plugin and reload and step them."""
    folder = tmp_path_factory.mktemp("fresh_process")
    torch.manual_seed(0)
    policies = {
        "cnn": DvrkCnnPolicy(make_config(DvrkCnnConfig, use_calibration=True), dataset_stats=dataset_stats()),
        "lstm": DvrkLstmPolicy(
            make_config(DvrkLstmConfig, holdout_camera="p2_right"),
            dataset_stats=dataset_stats(),
        ),
    }
    frames = [raw_observation(seed) for seed in range(5)]
    torch.save(frames, folder / "frames.pt")
    expected = {}
    for name, policy in policies.items():
        with torch.no_grad():
            policy.head.out.weight.normal_(0, 0.5)
            policy.kinematic_head.out.weight.normal_(0, 0.5)
        pre, post = make_dvrk_pre_post_processors(policy.config, dataset_stats())
        policy.eval()
        policy.reset()
        expected[name] = torch.stack([post(policy.select_action(pre(dict(f))))[0] for f in frames])
        for part in (policy, pre, post):
            part.save_pretrained(folder / name)
    code = FRESH_PROCESS % {"types": TYPES, "saved": list(policies)}
    result = subprocess.run(
        [sys.executable, "-c", code],
        cwd=folder,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return folder, expected


@pytest.mark.slow
@pytest.mark.every_release
def test_lerobot_discovers_every_policy_in_a_fresh_process(fresh_process):
    folder, _ = fresh_process
    found = json.loads((folder / "found.json").read_text())
    steps = [
        "RenameObservationsProcessorStep",
        "UnpackEnvironmentStateStep",
        "AddBatchDimensionProcessorStep",
        "DeviceProcessorStep",
        "NormalizerProcessorStep",
        "UnnormalizerProcessorStep",
        "DeviceProcessorStep",
    ]
    for name in TYPES:
        stem = name.removeprefix("dvrk_").capitalize()
        assert found[name] == [f"Dvrk{stem}Config", f"Dvrk{stem}Policy", steps]


@pytest.mark.slow
@pytest.mark.every_release
def test_saved_policy_reloads_in_a_fresh_process_with_identical_actions(fresh_process):
    """Through the saved pre/post-processors, step by step with reset(), as an evaluation tool runs it."""
    folder, expected = fresh_process
    reloaded = torch.load(folder / "actions.pt")
    for name, actions in expected.items():
        assert actions.shape == (5, 7)
        assert not torch.allclose(actions[0], actions[1])  # the frames matter, so equality is meaningful
        torch.testing.assert_close(reloaded[name], actions, atol=0, rtol=0)
    saved = json.loads((folder / "lstm" / "config.json").read_text())
    assert saved["type"] == "dvrk_lstm" and saved["holdout_camera"] == "p2_right"
    setpoints = {SETPOINT, SETPOINT_VALID, ARM1_POSE, ARM1_SETPOINT}
    assert set(saved["input_features"]) == {STATE, *setpoints, *(image_key(c) for c in CAMERAS)}
    assert ACTION in saved["output_features"]
