"""lerobot-train in two processes through `accelerate launch`, as LeRobot's multi-GPU guide runs it.

On the CPU: accelerate's multi-process launcher is the one of `--multi_gpu` (torchrun; `--cpu` starts
a single process), and lerobot-train with `--policy.device=cpu` makes its Accelerator a CPU one, so
the two processes train one data-parallel model over gloo.
"""

from __future__ import annotations

import re
import socket
import sys
from pathlib import Path

import pytest
import torch
from helpers.lerobot_cli import TINY, dataset_args, pretrained, run_script

from lerobot_policy_dvrk.modeling_dvrk import DvrkLstmPolicy

pytestmark = [pytest.mark.slow, pytest.mark.every_release]  # each release's lerobot-train and Accelerator

STEPS = 3


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_accelerate_launch_trains_dvrk_lstm_in_two_cpu_processes(synthetic_dataset, tmp_path):
    bin_dir = Path(sys.executable).parent
    run = tmp_path / "run"
    launch = ["launch", "--multi_gpu", "--num_processes=2", "--num_machines=1", "--mixed_precision=no"]
    launch += ["--dynamo_backend=no", f"--main_process_port={free_port()}", str(bin_dir / "lerobot-train")]
    output = run_script(
        bin_dir / "accelerate",
        *launch,
        "--policy.type=dvrk_lstm",
        "--policy.device=cpu",
        *dataset_args(synthetic_dataset),
        *TINY,
        f"--steps={STEPS}",
        f"--output_dir={run}",
        cwd=tmp_path,
        timeout=600,
    )
    # lerobot-train's Accelerator saw two processes ("2 x 2 = 4"; LeRobot 0.7: "2 x 2 dp workers x 1 grad
    # accum = 4")
    assert re.search(r"Effective batch size: 2 x 2 [^=\n]*= 4\b", output), output[-3000:]
    policy = DvrkLstmPolicy.from_pretrained(pretrained(run, STEPS))
    assert all(torch.isfinite(p).all() for p in policy.parameters())
    # Trained: the zero-initialised output layer has moved.
    assert policy.head.out.weight.abs().max() > 0
