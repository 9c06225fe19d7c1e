#!/usr/bin/env bash
# Training time per epoch, teacher forcing against autoregressive, measured in one run on the
# same data with the paper's drawing network (6 x 50, 100 windows of 150 steps, 5 batches an
# epoch, 1 thread):   bash onnx/bench-train.sh DEMO_DIR [EPOCHS]
# (DEMO_DIR from `bilateral teleop --task drawing --trials 24 --seed 1 --out DEMO_DIR`).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
data="$(cd "${1:?usage: bench-train.sh DEMO_DIR [EPOCHS]}" && pwd)"
epochs="${2:-3}"
"$here/setup.sh"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
cd "$here"
for mode in teacher-forcing autoregressive; do
    ../.venv/bin/python -m bilateral_train train --data "$data" --kind sm2sm --training "$mode" \
        --epochs "$epochs" --threads 1 --seed 1 --out "$tmp/$mode.onnx" >/dev/null 2>&1
done
../.venv/bin/python - "$tmp" "$epochs" <<'PY'
import json, sys, pathlib
tmp, epochs = pathlib.Path(sys.argv[1]), sys.argv[2]
rows = {m: json.loads((tmp / f"{m}.train.json").read_text())["seconds_per_epoch"]
        for m in ("teacher-forcing", "autoregressive")}
print(f"SM2SM 6x50 training, {epochs} epochs each, 1 thread [s/epoch]")
print(f"{'mode':<18}{'train':>8}{'validation':>12}{'x TF':>8}")
tf = rows["teacher-forcing"]["train"]
for m, r in rows.items():
    print(f"{m:<18}{r['train']:>8.2f}{r['validation']:>12.2f}{r['train'] / tf:>8.2f}")
PY
