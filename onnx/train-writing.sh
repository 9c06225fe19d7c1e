#!/usr/bin/env bash
# Trains the paper's writing models (experiment 3): the five variants, one model per letter as
# the paper recorded them (writing-{40,4}letters-{A,B}-VARIANT), 6 LSTM layers × 50 units, by
# issue 14's writing procedure (onnx/retrain/README.md, sittings 13–21, where each choice was
# measured):
# - windows of 400 steps (8 s: a letter and the next one's start) from anywhere in a trial,
#   30 of every mini-batch of 100 from t = 0, where a letter starts, with the trial's history
#   before the window run through the LSTM first (--window-history trial); the first state
#   primed for 10 steps; the first 10 steps weigh 10, a stroke's first steps 5 (which stroke
#   comes next is decided there); Gaussian noise of 0.03 on the normalised inputs;
# - teacher forcing for 400 epochs at 3e-3 cosine, a closed-loop score every 10 epochs on
#   `writing-near` (45, 50, 60, 70 mm, seeds from 10001; never the protocol's 55 and 65 mm);
# - then the AR variants from that pick: 40 epochs at 3e-5 with the same windows' teacher-
#   forcing loss added at weight 1, scored every 5 epochs on the same split; the SM2SM-AR's
#   rollout feeds back its virtual master alone (the slave half stays the recorded one), the
#   S2S-AR's its slave (it has nothing else);
# - training seeds by a seed race (train-lib.sh race_variants, bilateral_train/race.py): on 40
#   letters each variant trains seeds WRITING_SEEDS (default 1 2 3 4 5) to epoch
#   WRITING_RACE_EPOCH (100) and the WRITING_RACE_KEEP (2) best on the split train on, the AR
#   variants from those; the 4-letter set (not in the issue's targets) trains seeds
#   WRITING_SEEDS_4 (default 1); then, per variant, the survivor whose pick scores best on the
#   split (`pick-seed`), never the protocol. Why a race: one seed in five writes well for each
#   letter, the split tells which by epoch 100 (it keeps the seeds of both shipped SM2SM-AR
#   models), and training all five to the end cost twice the issue's 12 h.
# What differs by letter, measured: letter B learns from demonstrations recorded with a 1 mN·m
# random torque on the slave's reference (DART; `bilateral --config onnx/writing-dart.toml
# teleop …`, recorded by train-all.sh as DEMO_40-dart0.001), which show the slave put off
# course and brought back (unperturbed, B wrote 1/15 at 55 mm); letter A from the unperturbed
# ones (perturbed, 0–4/30 at every size tried), its windows moved up or down by up to 4 mm
# (--height-shift-m 0.004, the t = 0 windows kept), which widened the band of heights it
# writes at. The 4-letter set is one demonstration per height and letter, so it stays
# unperturbed for both letters (half of the perturbed B demonstrations fail their judge).
#   ./target/release/bilateral teleop --task writing --trials 66 --seed 1 --out runs/demos/writing-40
#   ./target/release/bilateral --config onnx/writing-dart.toml teleop --task writing --trials 66 --seed 1 \
#       --out runs/demos/writing-40-dart0.001
#   ./target/release/bilateral teleop --task writing --trials 12 --seed 1001 --out runs/demos/writing-4
# (trials cycle through heights 35, 55, 75 mm × letters A, B; the last trial of each of the six
# validates: 10 trials × 4 letters = 40 letters per height and letter train, resp. 1 trial = 4.)
# Usage: onnx/train-writing.sh [DEMO_40] [DEMO_4] [SETS...]   (SETS: 40 4; LETTERS="A B")
# DEMO_40_B (default DEMO_40-dart0.001): letter B's 40-letter demonstrations.
# WRITING_EXTRA: options added to every run's (a pilot's change to the procedure, e.g. --loss l1).
# WRITING_TF_END_4 (default: none, the 400 epochs): ends the 4-letter set's teacher forcing at
# that epoch of the 400-epoch schedule (`train --end-at`), the pick made among the snapshots so
# far; a budget lever (onnx/retrain/README.md, twenty-fourth sitting). Finished runs are
# skipped, so runs trained to another end must be moved away first.
# The runs go to MODELS_DIR/seeds and CHECKPOINTS_DIR/seeds (writing-Nletters-L-VARIANT for seed 1,
# writing-Nletters-L-seedS-VARIANT for the others), the picks to MODELS_DIR. Resumable like
# train-drawing.sh (a finished run is skipped, the picks are made again).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(dirname "$here")"
demo40="$(realpath "${1:-$repo/runs/demos/writing-40}")"
demo4="$(realpath "${2:-$repo/runs/demos/writing-4}")"
demo40b="$(realpath -m "${DEMO_40_B:-$demo40-dart0.001}")"
shift 2 || shift $#
sets=("$@")
[[ ${#sets[@]} -gt 0 ]] || sets=(40 4)
models="${MODELS_DIR:-models}" checkpoints="${CHECKPOINTS_DIR:-checkpoints}"
read -r -a letters <<<"${LETTERS:-A B}"
read -r -a seeds_40 <<<"${WRITING_SEEDS:-1 2 3 4 5}"
read -r -a seeds_4 <<<"${WRITING_SEEDS_4:-1}"
race_epoch="${WRITING_RACE_EPOCH:-100}" race_keep="${WRITING_RACE_KEEP:-2}"
"$here/setup.sh"
cd "$here"
# shellcheck source-path=SCRIPTDIR source=train-lib.sh
source "$here/train-lib.sh"
# shellcheck disable=SC2034  # common, tf, ar, ar_sm2sm, select_tf and select_ar are read by train-lib.sh

tf_schedule=(--training teacher-forcing --epochs 400 --patience 400 --lr 3e-3)
ar=(--training autoregressive --ar-reset-steps 10 --ar-tf-weight 1 --epochs 40 --patience 40 --lr 3e-5)
ar_sm2sm=(--ar-feedback master)
select_tf=(--select-every 10 --select-split writing-near)
select_ar=(--select-every 5 --select-split writing-near)
# The data and network options of seed SEED, for race_variants: the letter's demonstrations
# ($demo), the letter ($letter) and its height shift ($shifted), as the loop below sets them.
common_for_seed() {
    common=(--data "$demo" --where "letter=$letter" --layers 6 --units 50 --window 400 --batch 100
        --batches-per-epoch 5 --seed "$1" --threads 1 --prime-steps 10 --t0-windows 30
        --window-starts any --window-history trial --first-steps-weight 10 --stroke-start-weight 5
        --input-noise 0.03 "${shifted[@]}")
    local extra
    read -r -a extra <<<"${WRITING_EXTRA:-}"
    common+=(${extra[@]+"${extra[@]}"})
}
# The demonstrations of every set and letter, checked before any training: the 4-letter set
# comes hours after the 40-letter one.
demo_for() { # SET LETTER: the folder of that set's demonstrations of the letter, in $demo
    [[ $1 == 40 || $1 == 4 ]] || { echo "train-writing.sh: unknown training set '$1' (40 or 4)" >&2; exit 2; }
    [[ $2 == A || $2 == B ]] || { echo "train-writing.sh: LETTERS: unknown '$2' (A or B)" >&2; exit 2; }
    case "$1$2" in
        40A) demo="$demo40" ;;
        40B) demo="$demo40b" ;;
        *) demo="$demo4" ;;
    esac
    [[ -f $demo/index.json ]] || { echo "train-writing.sh: no demonstrations in $demo (the commands above record them)" >&2; exit 2; }
}
for n in "${sets[@]}"; do for letter in "${letters[@]}"; do demo_for "$n" "$letter"; done; done
mkdir -p "$here/$models/seeds" "$here/$checkpoints/seeds"
for n in "${sets[@]}"; do
    for letter in "${letters[@]}"; do
        demo_for "$n" "$letter"
        shifted=()
        [[ $letter == A ]] && shifted=(--height-shift-m 0.004 --height-shift-t0 keep)
        if [[ $n == 40 ]]; then seeds=("${seeds_40[@]}"); else seeds=("${seeds_4[@]}"); fi
        tf=("${tf_schedule[@]}")
        [[ $n == 4 && -n ${WRITING_TF_END_4:-} ]] && tf+=(--end-at "$WRITING_TF_END_4")
        race_variants "writing-${n}letters-$letter" "$race_epoch" "$race_keep" "${seeds[@]}"
    done
done
