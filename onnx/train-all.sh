#!/usr/bin/env bash
# Records the paper's demonstration sets (where missing; the writing set twice, unperturbed and
# with writing-dart.toml's torque on the slave, see train-writing.sh) and trains all 35 models of the three
# experiments into onnx/models/, two runs at a time (one per core), then prints the budget
# table (python -m bilateral_train budget). Resumable: finished models are skipped, unfinished
# ones resume from onnx/checkpoints/; rerun after an interruption.
# Usage: onnx/train-all.sh [DEMO_ROOT]        (default: runs/demos; needs `cargo build --release`)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(dirname "$here")"
demos="$(realpath -m "${1:-$repo/runs/demos}")"
bilateral="$repo/target/release/bilateral"
[[ -x "$bilateral" ]] || { echo "train-all.sh: $bilateral missing: cargo build --release --bins" >&2; exit 2; }
"$here/setup.sh"

record() { # NAME TASK TRIALS SEED [CONFIG]
    local out="$demos/$1" config=()
    if [[ -f "$out/index.json" ]] && grep -q "\"trials_done\": $3," "$out/index.json"; then
        return
    fi
    [[ -n ${5:-} ]] && config=(--config "$5")
    "$bilateral" "${config[@]}" teleop --task "$2" --trials "$3" --seed "$4" --out "$out" --resume | tail -1
}
record drawing drawing 24 1
record erasing erasing 18 1
record writing-40 writing 66 1
record writing-40-dart0.001 writing 66 1 "$here/writing-dart.toml" # letter B's (train-writing.sh)
record writing-4 writing 12 1001

t0=$SECONDS
export SELECT_JOBS=1 # two lanes, each scoring one trial process at a time: 2 in all
logs="$demos/training-logs"
mkdir -p "$logs"
lane() { # LOG COMMAND...
    local log="$1"
    shift
    if ! "$@" >"$log" 2>&1; then
        echo "train-all.sh: $* failed; see $log" >&2
        return 1
    fi
}
( lane "$logs/lane-1.log" "$here/train-drawing.sh" "$demos/drawing" &&
  lane "$logs/lane-1b.log" "$here/train-erasing-seeds.sh" "$demos/erasing" 2 &&
  lane "$logs/lane-1c.log" "$here/train-writing.sh" "$demos/writing-40" "$demos/writing-4" 4 ) &
one=$!
( lane "$logs/lane-2.log" "$here/train-erasing-seeds.sh" "$demos/erasing" 4 &&
  lane "$logs/lane-2b.log" "$here/train-writing.sh" "$demos/writing-40" "$demos/writing-4" 40 ) &
two=$!
status=0
wait "$one" || status=1
wait "$two" || status=1
echo "train-all.sh: $((SECONDS - t0)) s of wall time in this run (logs in $logs)"
cd "$here"
../.venv/bin/python -m bilateral_train budget models/*.train.json
exit "$status"
