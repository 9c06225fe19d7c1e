#!/usr/bin/env bash
# Regenerates the three LSTM fixtures the inference benchmark measures (2x50, 4x50, 6x50, SM2SM,
# one teacher-forcing epoch: the weights only have to be realistic, not good):
#   bash services/bench/models/make_models.sh DEMO_DIR        (e.g. /work/data/drawing-demo)
# Needs the trainer's .venv (`bash onnx/setup.sh`).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
data="$(cd "${1:?usage: make_models.sh DEMO_DIR}" && pwd)"
cd "$here/../../../onnx"
for layers in 2 4 6; do
    ../.venv/bin/python -m bilateral_train train --data "$data" --kind sm2sm \
        --training teacher-forcing --layers "$layers" --units 50 --epochs 1 --seed 1 \
        --threads 1 --out "$here/lstm-${layers}x50.onnx"
    rm -f "$here/lstm-${layers}x50.loss.png" "$here/lstm-${layers}x50.ckpt.pt"
done
