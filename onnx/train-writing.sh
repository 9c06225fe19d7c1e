#!/usr/bin/env bash
# Trains the paper's writing models (experiment 3) into onnx/models/: the five variants, 6 LSTM
# layers × 50 units, mini-batches of 100 windows of 200 steps (4 s, at least one letter: the
# operator's letter period is 3.5 s at unit speed), on 40 and on 4 letters per height and letter.
# As the paper did, one model per letter (LETTERS="A B", the default: writing-40letters-A-*,
# -B-*, each trained on its letter's trials with --where letter=X and selected on its letter);
# LETTERS=both trains one model for both letters as before (writing-40letters-*).
#   ./target/release/bilateral teleop --task writing --trials 66 --seed 1 --out runs/demos/writing-40
#   ./target/release/bilateral teleop --task writing --trials 12 --seed 1001 --out runs/demos/writing-4
# (trials cycle through heights 35, 55, 75 mm × letters A, B; the last trial of each of the six
# validates: 10 trials × 4 letters = 40 letters per height and letter train, resp. 1 trial = 4.)
# Usage: [LETTERS="A B"|both] onnx/train-writing.sh [DEMO_40] [DEMO_4] [SETS...]   (SETS: 40 4)
# Resumable like train-drawing.sh. One epoch is 5 mini-batches for both sets (the same number of
# weight updates whatever the data size). Windows start where a letter starts
# (--window-starts letters: t = 0 and each later letter's first pen-down, from plan_segment),
# 10 of every batch at t = 0; the first state primed for 10 steps. The procedure of issue 14:
# teacher forcing 300 epochs at 3e-3 cosine, a closed-loop score every 20 epochs on the writing
# split (45, 60, 70 mm; never the protocol's 55 and 65), then long AR from the pick: 200 epochs at
# 1e-4, scored every 10. Early stopping by the offline loss is off (--patience = --epochs).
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
# shellcheck disable=SC2034  # common, tf, ar, select_tf and select_ar are read by train-lib.sh

tf=(--training teacher-forcing --epochs 300 --patience 300 --lr 3e-3)
ar=(--training autoregressive --ar-reset-steps 10 --epochs 200 --patience 200 --lr 1e-4)
select_tf=(--select-every 20 --select-split writing-between)
select_ar=(--select-every 10 --select-split writing-between)
read -r -a letters <<<"${LETTERS:-A B}"
for n in "${sets[@]}"; do
    case "$n" in
        40) demo="$demo40" ;;
        4) demo="$demo4" ;;
        *) echo "train-writing.sh: unknown training set '$n' (40 or 4)" >&2; exit 2 ;;
    esac
    for letter in "${letters[@]}"; do
        common=(--data "$demo" --layers 6 --units 50 --window 200 --batch 100 --batches-per-epoch 5
            --seed 1 --threads 1 --prime-steps 10 --t0-windows 10 --window-starts letters)
        case "$letter" in
            both) five_variants "writing-${n}letters" ;;
            A | B)
                common+=(--where "letter=$letter")
                five_variants "writing-${n}letters-$letter"
                ;;
            *) echo "train-writing.sh: LETTERS: unknown '$letter' (A, B or both)" >&2; exit 2 ;;
        esac
    done
done
