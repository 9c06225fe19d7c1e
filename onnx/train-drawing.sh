#!/usr/bin/env bash
# Trains the paper's five drawing models into onnx/models/ from a demonstration folder made by
#   ./target/release/bilateral teleop --task drawing --trials 24 --seed 1 --out runs/demos/drawing
# Usage: onnx/train-drawing.sh [DEMO_FOLDER]        (default: runs/demos/drawing)
# Resumable: a model whose .onnx and .train.json exist is skipped, an unfinished one resumes
# from its checkpoint in onnx/checkpoints/ (git-ignored). Paper settings: 6 LSTM layers x 50
# units, 100 random windows of 150 steps; epochs sized for about 6 minutes per model on one
# core (README.md, "Measured"). The autoregressive models start from their teacher-forcing
# model's best weights (--init-from): from scratch, 50 autoregressive epochs left SM2SM-AR at
# 10x the teacher-forcing model's validation loss, its rollout not following the ruler; the
# paper trained them for many more epochs than 6 minutes of one core allow.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(dirname "$here")"
demo="$(realpath "${1:-$repo/runs/demos/drawing}")"
"$here/setup.sh"
cd "$here"

# shellcheck source-path=SCRIPTDIR source=train-lib.sh
source "$here/train-lib.sh"
# shellcheck disable=SC2034  # common, tf and ar are read by train-lib.sh

common=(--data "$demo" --layers 6 --units 50 --window 150 --batch 100 --seed 1 --threads 1)
tf=(--training teacher-forcing --epochs 110 --patience 30 --lr 3e-3)
ar=(--training autoregressive --ar-reset-steps 10 --epochs 50 --patience 20 --lr 1e-4)
five_variants drawing
