#!/usr/bin/env bash
# The main job on the embedded default: synthetic trials (or the real release when DVRK_RAW_DIR is set)
# -> LeRobot dataset -> a short dvrk_lstm training -> offline evaluation against the baselines.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
out="${1:-outputs/quickstart}"
bin="${DVRK_VENV:-.venv}/bin"  # DVRK_VENV=.venv-lerobot-0.4: the same job with LeRobot 0.4.4
rm -rf "$out"
mkdir -p "$out"

if [ -n "${DVRK_RAW_DIR:-}" ]; then
    raw="$DVRK_RAW_DIR"
    trials="${DVRK_TRIALS:-$($bin/python -c "import sys; from lerobot_dvrk_conversion.raw_layout import list_trials; t=list_trials(__import__('pathlib').Path(sys.argv[1])); print(f'{t[0]}-{t[-1]}')" "$raw")}"
else
    raw="$out/raw/Data"
    $bin/lerobot-dvrk synth "$raw" --trials 6
    trials=1-6
fi

$bin/lerobot-dvrk convert --raw-dir "$raw" --repo-id local/dvrk_quickstart --root "$out/dataset" --trials "$trials"
# Trial-level split (the authors' where it applies, else the last ~1/6 held out); LeRobot takes episode indices.
read -r train_eps test_trials < <($bin/python - "$out/dataset" <<'PY'
import sys
from pathlib import Path

import pandas as pd

from lerobot_dvrk.core.trials import format_trials, split_trials

eps = pd.concat(pd.read_parquet(p) for p in sorted(Path(sys.argv[1], "meta/episodes").glob("*/*.parquet")))
split = split_trials(eps["trial"])
print(split.describe(), file=sys.stderr)
index = dict(zip(eps["trial"], eps["episode_index"]))
print(",".join(str(index[t]) for t in split.train), format_trials(split.test))
PY
)

# lerobot-train's tracker off (Weights & Biases before LeRobot 0.7, Trackio from 0.7 on): nothing leaves
# the machine. One argument a line, none with a space: split on purpose below.
tracker_off="$($bin/python -m lerobot_dvrk.core.lerobot_compat.tracking)"
# LeRobot's lerobot-train with the frames decoded once into a cache at the policy's input size (a progress
# bar), so the first step does not wait for video decoders; its DataLoader workers fit the machine's cores.
$bin/lerobot-dvrk train --frame-cache "$out/frame_cache" -- --policy.type=dvrk_lstm --dataset.repo_id=local/dvrk_quickstart --dataset.root="$out/dataset" \
    --dataset.episodes="[$train_eps]" --policy.push_to_hub=false --policy.device=cpu \
    --steps="${DVRK_STEPS:-50}" --batch_size=8 --policy.image_size=64 --save_freq=1000000 --log_freq=50 \
    --output_dir="$out/train" --job_name=dvrk_quickstart $tracker_off
$bin/lerobot-dvrk evaluate --policy.path "$out/train/checkpoints/last/pretrained_model" \
    --dataset.root "$out/dataset" --episodes "$test_trials" --out "$out/eval"
checkpoint="$out/train/checkpoints/last/pretrained_model"
cat <<EOF

quickstart done. Outputs in $out/:
  raw/Data/   the synthetic raw trials (none when DVRK_RAW_DIR is set)
  dataset/    the LeRobot dataset of trials $trials
  train/      the dvrk_lstm run; its checkpoint: $checkpoint
  eval/       the policy beside the baselines on trials $test_trials (results.md, metrics.json, plots/)
Next:
  $bin/lerobot-dvrk closed-loop --policy.path $checkpoint --dataset.root $out/dataset --episodes $test_trials
  $bin/lerobot-dataset-viz --repo-id local/dvrk_quickstart --root $out/dataset --episode-index 0
  DVRK_RAW_DIR=path/to/d-lfd/Data DVRK_STEPS=2000 make quickstart   # the real trials
EOF
