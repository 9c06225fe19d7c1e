#!/usr/bin/env bash
# Trains the paper's erasing models (experiment 2) into onnx/models/: the five variants with 2
# and with 4 LSTM layers × 50 units, mini-batches of 100 windows of 300 steps (6 s), from
#   ./target/release/bilateral teleop --task erasing --trials 18 --seed 1 --out runs/demos/erasing
# (6 trials per paper height 35, 55, 75 mm: the last of each validates, the other 15 train —
# the paper's 15 demonstrations).
# Usage: onnx/train-erasing.sh [DEMO_FOLDER] [LAYERS...]   (default: runs/demos/erasing, 2 4)
# TRAIN_SEED (default 1): the training seed; another seed names its models
# erasing-LAYERSlayers-seedSEED-VARIANT (the seed sweep of onnx/retrain/run.sh erasing-seeds).
# Two cores: run `train-erasing.sh DIR 2` and `train-erasing.sh DIR 4` side by side
# (onnx/train-all.sh does). Resumable like train-drawing.sh, and the same procedure (issue 14):
# teacher forcing at 3e-3 cosine with a closed-loop score every 10 epochs on the erasing split
# (40, 50, 60, 70 mm: between the protocol's heights, seeds from 10001), then AR at 1e-4 for 150
# epochs from the pick, scored every 5 (150, not 60: measured on two training seeds, the AR
# phase's split score still rose after epoch 60, and the picks did better on the protocol;
# onnx/retrain/README.md, sixth sitting); the first state primed for 10 steps (in erasing every
# out-of-band reversal of the shipped models was in the first 2 s), 10 windows a batch from t = 0.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(dirname "$here")"
demo="$(realpath "${1:-$repo/runs/demos/erasing}")"
shift || true
layers=("$@")
[[ ${#layers[@]} -gt 0 ]] || layers=(2 4)
"$here/setup.sh"
cd "$here"
# shellcheck source-path=SCRIPTDIR source=train-lib.sh
source "$here/train-lib.sh"
# shellcheck source-path=SCRIPTDIR source=erasing-recipe.sh
source "$here/erasing-recipe.sh"
seed="${TRAIN_SEED:-1}"
suffix=""
[[ $seed == 1 ]] || suffix="-seed$seed"
for l in "${layers[@]}"; do
    erasing_common "$demo" "$l" "$seed"
    five_variants "erasing-${l}layers$suffix"
done
