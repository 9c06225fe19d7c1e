#!/usr/bin/env bash
# The shipped erasing models (experiment 2, issue 14): train-erasing.sh's procedure
# (erasing-recipe.sh) with training seeds 1, 2 and 3 (ERASING_SEEDS) by a seed race
# (train-lib.sh race_variants, bilateral_train/race.py): every seed of a teacher-forcing variant
# trains to epoch ERASING_RACE_EPOCH (50 of 150) and pauses, the ERASING_RACE_KEEP (2) whose
# best snapshot by then scores best on the selection split train on, the AR variants start
# from those; then, per variant, the survivor whose closed-loop pick scores best on the split
# (`pick-seed`: successes, then the secondary measure, then the validation loss; never the
# protocol) is copied to MODELS_DIR/erasing-LAYERSlayers-VARIANT.{onnx,train.json,loss.png}.
# Every variant gets the same seeds and race, so the comparison stays fair. Measured: with 2
# layers the proposed SM2SM-AR's split pick scored 8/12 (seed 1), 12/12 (seed 2) and 5/12
# (seed 3), and the protocol 46.7, 66.7 and 53.3 % (onnx/retrain/README.md, seventh sitting);
# raced on the finished runs' own snapshots, the race keeps the shipped seed of nine variants
# of ten and saves 84 of 289 min of one core (twenty-third sitting).
# Usage: onnx/train-erasing-seeds.sh [DEMO_FOLDER] [LAYERS...]   (default: runs/demos/erasing, 2 4)
# The runs go to MODELS_DIR/seeds and CHECKPOINTS_DIR/seeds (seed 1 named
# erasing-LAYERSlayers-VARIANT, the others erasing-LAYERSlayers-seedSEED-VARIANT, each race as
# erasing-LAYERSlayers-VARIANT.race.json); resumable like train-erasing.sh (a finished run is
# skipped, the races and the picks are made again).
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
read -r -a seeds <<<"${ERASING_SEEDS:-1 2 3}"
race_epoch="${ERASING_RACE_EPOCH:-50}" race_keep="${ERASING_RACE_KEEP:-2}"
mkdir -p "$here/${MODELS_DIR:-models}/seeds" "$here/${CHECKPOINTS_DIR:-checkpoints}/seeds"
for l in "${layers[@]}"; do
    common_for_seed() { erasing_common "$demo" "$l" "$1"; }
    race_variants "erasing-${l}layers" "$race_epoch" "$race_keep" "${seeds[@]}"
done
