#!/usr/bin/env bash
# Trains the paper's writing models (experiment 3) into onnx/models/: the five variants, 6 LSTM
# layers × 50 units, mini-batches of 100 windows of 200 steps (4 s), on 40 and on 4 letters per
# height and letter. One model writes both letters: a trial starts at its letter's first stroke
# (the paper's initial position), which tells the model which letter it is writing.
#   ./target/release/bilateral teleop --task writing --trials 66 --seed 1 --out runs/demos/writing-40
#   ./target/release/bilateral teleop --task writing --trials 12 --seed 1001 --out runs/demos/writing-4
# (trials cycle through heights 35, 55, 75 mm × letters A, B; the last trial of each of the six
# validates: 10 trials × 4 letters = 40 letters per height and letter train, resp. 1 trial = 4.)
# Usage: onnx/train-writing.sh [DEMO_40] [DEMO_4] [SETS...]   (SETS: 40 4, the default both)
# Resumable like train-drawing.sh. One epoch is 5 mini-batches for both sets (the same number of
# weight updates whatever the data size, 1500 at most for teacher forcing): the drawing models'
# 1 mini-batch per epoch left the writing models' training loss still falling at epoch 110
# (110 updates), and none of them wrote a letter.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(dirname "$here")"
demo40="$(realpath "${1:-$repo/runs/demos/writing-40}")"
demo4="$(realpath "${2:-$repo/runs/demos/writing-4}")"
shift 2 || shift $#
sets=("$@")
[[ ${#sets[@]} -gt 0 ]] || sets=(40 4)
"$here/setup.sh"
cd "$here"
# shellcheck source-path=SCRIPTDIR source=train-lib.sh
source "$here/train-lib.sh"
# shellcheck disable=SC2034  # common, tf and ar are read by train-lib.sh

tf=(--training teacher-forcing --epochs 300 --patience 60 --lr 3e-3)
ar=(--training autoregressive --ar-reset-steps 10 --epochs 80 --patience 30 --lr 1e-4)
for n in "${sets[@]}"; do
    case "$n" in
        40) demo="$demo40" ;;
        4) demo="$demo4" ;;
        *) echo "train-writing.sh: unknown training set '$n' (40 or 4)" >&2; exit 2 ;;
    esac
    common=(--data "$demo" --layers 6 --units 50 --window 200 --batch 100 --batches-per-epoch 5
        --seed 1 --threads 1)
    five_variants "writing-${n}letters"
done
