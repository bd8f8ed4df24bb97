"""The in-process closed loop (`lerobot-dvrk closed-loop`'s path) for the recipe: total time and the share
spent in the policy.

    .venv/bin/python benchmarks/bench_closed_loop.py --root <conversion> --episodes 26-30 \
        --policy.path <recipe>/checkpoints/last/pretrained_model

Runs every listed trial in closed loop (lerobot_dvrk.evaluation.closed_loop_runner) with the policy, as
the command does, and prints the wall time of the whole (opening the dataset and loading the policy
included), the time inside the policy (its processors and select_action, per step), the rest (decoding
the frames it reads, the simulated arm, the guard), and the machine and its load. Without
--policy.path the recipe's architecture, freshly initialised, stands in (dvrk_lstm on the three left
cameras at 32 px: the time does not depend on the weights). Target: 5 trials within 2 minutes on 2
cores.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
from fixtures import bench_dataset, make_policy_setup
from measure import load, machine

RECIPE = {"image_size": 32, "cameras": ["p1_left", "p2_left", "p3_left"], "encoder": "small_cnn"}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    parser.add_argument("--root", type=Path, help="a converted dataset (default: the 4-trial benchmark one)")
    parser.add_argument("--repo-id", default="local/dvrk_bench")
    parser.add_argument(
        "--episodes", default=None, help="trial numbers (default: every trial of the dataset)"
    )
    parser.add_argument("--policy.path", dest="policy", type=Path, default=None)
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads (default 1)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    started = time.perf_counter()
    from lerobot_dvrk.core.trials import format_trials, parse_trials
    from lerobot_dvrk.evaluation.closed_loop_controllers import PolicyController
    from lerobot_dvrk.evaluation.closed_loop_runner import run_closed_loop
    from lerobot_dvrk.evaluation.replay_data import ReplayDataset

    root = bench_dataset(args.root, args.repo_id)
    print(f"machine: {machine()}\ndataset: {root}\n{load()}", flush=True)
    data = ReplayDataset(root, repo_id=args.repo_id)
    trials = parse_trials(args.episodes) if args.episodes else data.trials
    if args.policy is not None:
        controller = PolicyController.from_pretrained(args.policy)
        what = str(args.policy)
    else:
        setup = make_policy_setup("dvrk_lstm", root, args.repo_id, **RECIPE)
        setup.policy.eval()
        controller = PolicyController(setup.policy, setup.preprocessor, setup.postprocessor)
        what = "dvrk_lstm at the recipe's settings, freshly initialised"
    print(f"policy: {what}; reads {list(controller.image_keys)}; torch threads {args.threads}")
    steps, in_policy = 0, 0.0
    for trial in trials:
        t0 = time.perf_counter()
        result = run_closed_loop(controller, data, trial)
        spent = time.perf_counter() - t0
        steps += len(result.states)
        in_policy += result.controller_s
        print(
            f"  trial {trial}: {len(result.states)} steps in {spent:.1f} s "
            f"(policy {result.controller_s:.1f} s); "
            f"distance mean {result.metrics['distance_mean_mm']:.3f} mm",
            flush=True,
        )
    total = time.perf_counter() - started
    print(
        f"closed loop of {len(trials)} trials ({format_trials(trials)}, {steps} steps): "
        f"{total:.1f} s in all, {in_policy:.1f} s in the policy ({in_policy / total:.0%}), "
        f"{total - in_policy:.1f} s the rest "
        f"(dataset, loading, frames, sim, guard); {1000 * in_policy / steps:.1f} ms a policy step\n{load()}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
