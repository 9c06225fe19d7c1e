#!/usr/bin/env bash
# Behaviour check for a redesign that must not change behaviour: a lockstep run with a fixed
# seed writes a samples.npy (and trace.npy) byte-identical to the one a reference commit writes.
#
#   bash tests/same-samples.sh REF            # e.g. the commit before the redesign
#
# Builds the working tree, then REF in a temporary worktree with its own target folder
# (target/same-samples-ref, kept, so a second check builds incrementally), then runs the same
# trials with both: teleop of every task and an autonomous drawing run, seed 5. Exits 1 on
# any difference.
# Not part of run-all.sh: it compares two commits, and the simulator may change between any
# two that are not a pure redesign.
set -euo pipefail
cd "$(dirname "$0")/.."
ref="${1:?usage: tests/same-samples.sh REF}"
work="$(mktemp -d)"
trap 'git worktree remove --force "$work/ref" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT
export ORT_DYLIB_PATH="${ORT_DYLIB_PATH:-$(bash onnx/ort-dylib.sh)}"
target="$(pwd)/target"
packages=(-p bilateral -p bilateral-sim -p bilateral-controller -p bilateral-recorder -p bilateral-inference)

cargo build --release "${packages[@]}"
git worktree add --detach "$work/ref" "$ref" >/dev/null
(cd "$work/ref" && CARGO_TARGET_DIR="$target/same-samples-ref" cargo build --release "${packages[@]}")

model="$(pwd)/onnx/models/drawing-sm2sm-ar.onnx"
differ=0
for side in ref head; do
    exe="$target/release/bilateral"
    [[ $side == ref ]] && exe="$target/same-samples-ref/release/bilateral"
    for task in drawing erasing writing; do
        "$exe" teleop --task "$task" --trials 1 --seed 5 --out "$work/$side/$task" >/dev/null
    done
    "$exe" run --model "$model" --task drawing --trials 1 --seed 5 --out "$work/$side/run" >/dev/null
done
for run in drawing erasing writing run; do
    for file in samples.npy trace.npy; do
        a="$work/ref/$run/trial-000/$file" b="$work/head/$run/trial-000/$file"
        if cmp -s "$a" "$b"; then
            echo "same      $run/$file  $(sha256sum "$a" | cut -c1-16)"
        else
            echo "DIFFERENT $run/$file"
            differ=1
        fi
    done
done
exit "$differ"
