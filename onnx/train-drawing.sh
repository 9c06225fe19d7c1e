#!/usr/bin/env bash
# Trains the paper's five drawing models into onnx/models/ from a demonstration folder made by
#   ./target/release/bilateral teleop --task drawing --trials 24 --seed 1 --out runs/demos/drawing
# Usage: onnx/train-drawing.sh [DEMO_FOLDER]        (default: runs/demos/drawing)
# Resumable: a model whose .onnx and .train.json exist is skipped, an unfinished one resumes
# from its checkpoint in onnx/checkpoints/ (git-ignored), its closed-loop scores with it. Paper
# settings: 6 LSTM layers x 50 units, 100 random windows of 150 steps (10 of them from t = 0),
# the first state primed for 10 steps (CONTRACT.md, "Priming"). The procedure of issue 14 (the
# pilot's recipe): teacher forcing at lr 3e-3 (cosine to 3e-4) for 150 epochs, a closed-loop
# score every 10 epochs on the off-grid split (bilateral_train/selection.py; never the reported
# protocol), the best-scoring snapshot shipped; then AR at lr 1e-4 for 60 epochs from that pick,
# scored every 5. The offline validation does not stop a run early (--patience = --epochs):
# it does not predict closed-loop success. Needs target/release/bilateral (cargo build --release).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(dirname "$here")"
demo="$(realpath "${1:-$repo/runs/demos/drawing}")"
"$here/setup.sh"
cd "$here"

# shellcheck source-path=SCRIPTDIR source=train-lib.sh
source "$here/train-lib.sh"
# shellcheck disable=SC2034  # common, tf, ar, select_tf and select_ar are read by train-lib.sh

common=(--data "$demo" --layers 6 --units 50 --window 150 --batch 100 --seed 1 --threads 1
    --prime-steps 10 --t0-windows 10)
tf=(--training teacher-forcing --epochs 150 --patience 150 --lr 3e-3)
ar=(--training autoregressive --ar-reset-steps 10 --epochs 60 --patience 60 --lr 1e-4)
select_tf=(--select-every 10 --select-split drawing-offgrid)
select_ar=(--select-every 5 --select-split drawing-offgrid)
five_variants drawing
