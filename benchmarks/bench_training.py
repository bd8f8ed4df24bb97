"""lerobot-train on CPU: steps/s and peak memory of each policy at its default settings.

    .venv/bin/python benchmarks/bench_training.py                        # dvrk_cnn, dvrk_lstm; both paths
    .venv/bin/python benchmarks/bench_training.py --policies dvrk_cnn,dvrk_rnn,dvrk_gru,dvrk_lstm --steps 64

Each run is the real command line in a child process, lerobot-train's defaults throughout (batch 8,
num_workers 4, the policy's own defaults), on the 4-trial benchmark dataset (or --root):
  video   `python -m lerobot.scripts.lerobot_train ...` (LeRobot decodes the videos);
  cache   `python -m lerobot_dvrk.training.cached_train ...` (the same run, frames from the frame cache; its
          one-off build is done before timing).
From lerobot-train's own log: updt_s (forward/backward/optimizer) and data_s (waiting for the batch and
running the policy's preprocessor on it, which LeRobot 0.7 logs apart as prep_s and is added back here),
averaged over the second half of the log windows (the first ones include start-up and are served from
batches the 4 workers prefetched, 2 each, while the model was built); steps/s = 1 / (updt_s + data_s).
Peak memory is the PSS of the run and its DataLoader workers. Runs are interleaved policy by policy.
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
from pathlib import Path

from fixtures import POLICY_TYPES, bench_dataset, make_policy_setup
from measure import load, machine, run_process

from lerobot_dvrk.core.lerobot_compat.tracking import TRACKER_OFF_ARGS

_LOG = re.compile(r"\bstep:\d+ .*")
_TIMES = re.compile(r"\b(updt_s|data_s|prep_s):([\d.]+)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    parser.add_argument("--root", type=Path, help="a converted dataset (default: the 4-trial benchmark one)")
    parser.add_argument("--repo-id", default="local/dvrk_bench")
    parser.add_argument("--policies", default="dvrk_cnn,dvrk_lstm", help=f"any of {','.join(POLICY_TYPES)}")
    parser.add_argument("--paths", default="video,cache")
    parser.add_argument("--steps", type=int, default=32, help="training steps per run")
    parser.add_argument("--log-freq", type=int, default=8, help="steps per log window")
    parser.add_argument("--extra", default="", help="more lerobot-train arguments, space separated")
    args = parser.parse_args()
    root = bench_dataset(args.root, args.repo_id)
    with tempfile.TemporaryDirectory(prefix="bench_training_") as work:
        _run(args, root, Path(work))
    return 0


def _run(args, root: Path, work: Path) -> None:
    from lerobot_dvrk.core.lerobot_compat.runtime import LEROBOT_TRAIN_MODULE
    from lerobot_dvrk.training.frame_cache import ensure_frame_cache

    print(f"machine: {machine()}\ndataset: {root}\n{load()}")
    rows = []
    for policy in args.policies.split(","):
        for path in args.paths.split(","):
            command = [sys.executable, "-m"]
            if path == "cache":
                cache = work / "cache" / policy
                size = make_policy_setup(policy, root, args.repo_id).config.resolved_image_size
                ensure_frame_cache(args.repo_id, root, size, cache)
                command += ["lerobot_dvrk.training.cached_train", "--frame-cache", str(cache)]
            else:
                command += [LEROBOT_TRAIN_MODULE]
            command += [
                f"--dataset.repo_id={args.repo_id}",
                f"--dataset.root={root}",
                f"--policy.type={policy}",
                "--policy.device=cpu",
                "--policy.push_to_hub=false",
                f"--steps={args.steps}",
                f"--log_freq={args.log_freq}",
                "--save_checkpoint=false",
                *TRACKER_OFF_ARGS,
                f"--output_dir={work / 'runs' / f'{policy}-{path}'}",
                *args.extra.split(),
            ]
            before = load()
            log, peak = run_process(command, with_stderr=True)
            row = {"policy": policy, "path": path, "peak_gib": peak, **_rates(log), "load_before": before}
            rows.append(row)
            print(f"  {row}", flush=True)
    print(f"\n  {'policy':<11}{'path':<7}{'steps/s':>8}{'updt_s':>8}{'data_s':>8}{'peak GiB':>10}")
    for r in rows:
        print(f"  {r['policy']:<11}{r['path']:<7}{r['steps_per_s']:>8.2f}{r['updt_s']:>8.3f}"
              f"{r['data_s']:>8.3f}{r['peak_gib']:>10.2f}")  # fmt: skip
    print(load())


def _rates(log: str) -> dict:
    windows = []  # (updt_s, data_s) of each log window
    for line in _LOG.findall(log.replace("\r", "\n")):
        times = {name: float(value) for name, value in _TIMES.findall(line)}
        if "updt_s" in times and "data_s" in times:  # prep_s: LeRobot 0.7 on
            windows.append((times["updt_s"], times["data_s"] + times.get("prep_s", 0.0)))
    if len(windows) < 2:
        raise RuntimeError(f"lerobot-train logged {len(windows)} window(s); need --steps >= 2 x --log-freq")
    timed = windows[len(windows) // 2 :]
    update = sum(u for u, _ in timed) / len(timed)
    data = sum(d for _, d in timed) / len(timed)
    return {"steps_per_s": 1 / (update + data), "updt_s": update, "data_s": data}


if __name__ == "__main__":
    sys.exit(main())
