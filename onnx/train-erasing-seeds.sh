#!/usr/bin/env bash
# The shipped erasing models (experiment 2, issue 14): train-erasing.sh's procedure run with
# training seeds 1, 2 and 3 (ERASING_SEEDS), then, per variant, the seed whose closed-loop pick
# scores best on the selection split (`python -m bilateral_train pick-seed`: successes, then
# the secondary measure, then the validation loss; never the protocol) is copied to
# MODELS_DIR/erasing-LAYERSlayers-VARIANT.{onnx,train.json,loss.png}. Every variant gets the
# same seeds, so the comparison stays fair. Measured: with 2 layers the proposed SM2SM-AR's
# split pick scored 8/12 (seed 1), 12/12 (seed 2) and 5/12 (seed 3), and the protocol 46.7,
# 66.7 and 53.3 % (onnx/retrain/README.md, seventh sitting).
# Usage: onnx/train-erasing-seeds.sh [DEMO_FOLDER] [LAYERS...]   (default: runs/demos/erasing, 2 4)
# The runs go to MODELS_DIR/seeds and CHECKPOINTS_DIR/seeds (seed 1 named
# erasing-LAYERSlayers-VARIANT, the others erasing-LAYERSlayers-seedSEED-VARIANT); resumable
# like train-erasing.sh (a finished run is skipped, the picks are made again).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(dirname "$here")"
demo="$(realpath "${1:-$repo/runs/demos/erasing}")"
shift || true
layers=("$@")
[[ ${#layers[@]} -gt 0 ]] || layers=(2 4)
# shellcheck source-path=SCRIPTDIR source=train-lib.sh
source "$here/train-lib.sh"
models="${MODELS_DIR:-models}" checkpoints="${CHECKPOINTS_DIR:-checkpoints}"
read -r -a seeds <<<"${ERASING_SEEDS:-1 2 3}"
mkdir -p "$here/$models/seeds" "$here/$checkpoints/seeds"
for l in "${layers[@]}"; do
    for seed in "${seeds[@]}"; do
        MODELS_DIR="$models/seeds" CHECKPOINTS_DIR="$checkpoints/seeds" TRAIN_SEED="$seed" \
            bash "$here/train-erasing.sh" "$demo" "$l"
    done
    cd "$here"
    MODELS_DIR="$models" pick_seeds "erasing-${l}layers" "${seeds[@]}"
done
