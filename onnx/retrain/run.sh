#!/usr/bin/env bash
# The retrain of issue 14 ("Learned policies that work") into onnx/retrain/, beside the shipped
# set, by the same scripts and procedure as onnx/train-{erasing,writing}.sh, most important
# models first (the proposed SM2SM-AR and its teacher-forcing start, then the rest). Resumable:
# each model resumes from its checkpoint here (.pt, kept in git between sittings) and a
# finished model (.onnx + .train.json) is skipped.
# Usage: onnx/retrain/run.sh COMMAND [ARGS...]   (`run.sh help` prints this)
#   The shipped models' procedures, one job per core at low priority, each in its own session:
#     setsid nohup bash onnx/retrain/run.sh writing A > LOG 2>&1 < /dev/null &   (and B beside it)
#     erasing | writing A|B | erasing-rest LAYERS SEED [VARIANTS...] | erasing-seeds LAYERS SEED
#     drawing-first-touch A|B | record-writing-perturbed
#   Scoring and shipping:
#     score-writing-five NAME|PATH.onnx   a writing model on the protocol with five seed sets
#     ship-writing EVAL_DIR               the writing procedure's new picks into onnx/models,
#                                         swept, docs/results/writing updated, budget printed
#     budget-raced [PREFIX]               a raced procedure's cost (writing; erasing)
#   Pilots (experiments, into retrain/pilot/; what each measured: README.md, by sitting):
#     pilot-writing-extra TAG LETTER SEED OPTION...   the writing procedure with options added
#     pilot-writing-4-end EPOCH [LETTERS [VARIANTS]]  the 4-letter set, teacher forcing ended at EPOCH
#     pilot-writing-strokes LETTER SEED START END [NOISE [FIRST [SPAN|- [HISTORY [HEIGHT_SHIFT_M]]]]]
#     pilot-writing-strokes-{ar,tf} LR EPOCHS LETTER SEED START END NOISE FIRST [SPAN|- [HISTORY]]
#     pilot-writing-strokes-vm LR EPOCHS RESET LETTER SEED START END NOISE FIRST [SPAN|- [HISTORY]]
#     pilot-writing-strokes-{ar-quiet,ar-scratch} LR EPOCHS LETTER SEED START END NOISE FIRST
#         [SPAN|- [HISTORY [HEIGHT_SHIFT_M [HEIGHT_SHIFT_T0]]]]
#     pilot-writing-strokes-ar-mix[-shift] W LR EPOCHS all|master LETTER SEED START END NOISE FIRST
#         [SPAN|- [HISTORY [HEIGHT_SHIFT_M [HEIGHT_SHIFT_T0]]]]
#     pilot-writing-strokes-{smooth,dropout} ...      (their case below names the arguments)
#     pilot-writing-s2m-t0 A|B | pilot-writing-b-long-t0-ar-free RESET
#     pilot-writing, pilot-writing-{a,b}-*  (no arguments; the list: grep "^    pilot-" run.sh)
#     pilot-drawing-seed2 | pilot-drawing-ends | pilot-drawing-noise SIGMA | pilot-drawing-ar-long
#     pilot-drawing-vm LR EPOCHS RESET
#     pilot-erasing-seed LAYERS SEED | pilot-erasing-ar-long LAYERS SEED EPOCHS
#     pilot-erasing-ar-reset LAYERS SEED RESET
set -euo pipefail
# Started in its own session (setsid nohup …), a job is its own autogroup, and nice orders
# processes only within a group: lower the group too, so builds and tests in other sessions
# keep their share (README, top). Not when run from a terminal: that would lower the terminal.
if [[ "$(ps -o sid= -p $$ | tr -d ' ')" == "$$" ]]; then
    echo "${RETRAIN_AUTOGROUP_NICE:-10}" > "/proc/$$/autogroup" 2>/dev/null || true
fi
here="$(cd "$(dirname "$0")" && pwd)"
onnx="$(dirname "$here")"
demos="$(dirname "$onnx")/runs/demos"
export MODELS_DIR=retrain CHECKPOINTS_DIR=retrain SELECT_JOBS=1
# A letter's SM2SM on the 40-letter set with 8 s windows from anywhere, into retrain/pilot/NAME.
long_window() {
    local letter=$1 name=$2
    shift 2
    mkdir -p "$here/pilot"
    cd "$onnx"
    local data=() folder folders
    IFS=: read -ra folders <<< "${WRITING_DEMOS:-$demos/writing-40}"
    for folder in "${folders[@]}"; do data+=(--data "$folder"); done
    nice -n 15 ../.venv/bin/python -m bilateral_train train "${data[@]}" --layers 6 --units 50 \
        --window 400 --batch 100 --batches-per-epoch 5 --seed 1 --threads 1 --prime-steps 10 \
        --t0-windows 10 --window-starts any --where "letter=$letter" --kind sm2sm --select-split "${SELECT_SPLIT:-writing-between}" \
        --select-jobs 1 "$@" --out "retrain/pilot/$name.onnx" --checkpoint "retrain/pilot/$name.pt" --resume
}
long_window_b() { long_window B "$@"; }
# The procedure's SM2SM pair (README, "Made with": teacher forcing 150 epochs at 3e-3 picked
# in closed loop, then AR 60 epochs at 1e-4 from its pick) into retrain/pilot/NAME-sm2sm-
# {wo-ar,ar}: NAME SEED SPLIT, then the data and network options of the task's procedure.
sm2sm_pilot() {
    local name=$1 seed=$2 split=$3
    shift 3
    mkdir -p "$here/pilot"
    cd "$onnx"
    local common=("$@" --batch 100 --seed "$seed" --threads 1 --prime-steps 10 --t0-windows 10
                  --select-jobs 1 --kind sm2sm --select-split "$split")
    nice -n 15 ../.venv/bin/python -m bilateral_train train "${common[@]}" --training teacher-forcing \
        --epochs 150 --patience 150 --lr 3e-3 --select-every 10 \
        --out "retrain/pilot/$name-sm2sm-wo-ar.onnx" --checkpoint "retrain/pilot/$name-sm2sm-wo-ar.pt" --resume
    nice -n 15 ../.venv/bin/python -m bilateral_train train "${common[@]}" --training autoregressive \
        --ar-reset-steps 10 --epochs 60 --patience 60 --lr 1e-4 --select-every 5 \
        --init-from "retrain/pilot/$name-sm2sm-wo-ar.pt" \
        --out "retrain/pilot/$name-sm2sm-ar.onnx" --checkpoint "retrain/pilot/$name-sm2sm-ar.pt" --resume
}
# Drawing with another training seed or selection split: NAME SEED SPLIT [OPTIONS...].
drawing_sm2sm_pilot() {
    sm2sm_pilot "$@" --data "$demos/drawing" --layers 6 --units 50 --window 150
}
# Erasing with LAYERS and another training seed, into retrain/pilot/erasing-LAYERSlayers-
# seedSEED-sm2sm-{wo-ar,ar}: the spread over seeds of the 2-layer proposed model (40.0 % on
# the protocol with seed 1, the paper 93.3 %).
erasing_sm2sm_pilot() {
    sm2sm_pilot "erasing-$1layers-seed$2" "$2" erasing-between --data "$demos/erasing" --layers "$1" \
        --units 50 --window 300
}
# An erasing SM2SM AR run at 1e-4 from a teacher-forcing checkpoint, scored every 5 epochs on
# the erasing split, into retrain/pilot/NAME-sm2sm-ar: LAYERS SEED FROM NAME EPOCHS RESET.
erasing_ar_pilot() {
    local layers=$1 seed=$2 from=$3 name=$4 epochs=$5 reset=$6
    mkdir -p "$here/pilot"
    cd "$onnx"
    nice -n 15 ../.venv/bin/python -m bilateral_train train --data "$demos/erasing" --layers "$layers" --units 50 \
        --window 300 --batch 100 --seed "$seed" --threads 1 --prime-steps 10 --t0-windows 10 --select-jobs 1 \
        --kind sm2sm --select-split erasing-between --training autoregressive --ar-reset-steps "$reset" \
        --epochs "$epochs" --patience "$epochs" --lr 1e-4 --select-every 5 --init-from "$from" \
        --out "retrain/pilot/$name-sm2sm-ar.onnx" --checkpoint "retrain/pilot/$name-sm2sm-ar.pt" --resume
}
# AR for EPOCHS (the procedure: 60) at 1e-4 from the teacher-forcing pick of the erasing
# SM2SM run with LAYERS and SEED (seed 1: the procedure's own run in retrain/, else the seed
# pilot's), into retrain/pilot/erasing-LAYERSlayers-seedSEED-arEPOCHS-sm2sm-ar.
erasing_ar_long() {
    local layers=$1 seed=$2 epochs=$3
    local from="retrain/pilot/erasing-${layers}layers-seed$seed-sm2sm-wo-ar.pt"
    [[ $seed == 1 ]] && from="retrain/seeds/erasing-${layers}layers-sm2sm-wo-ar.pt"
    erasing_ar_pilot "$layers" "$seed" "$from" "erasing-${layers}layers-seed$seed-ar$epochs" "$epochs" 10
}
# The procedure's erasing AR phase (150 epochs from the teacher-forcing pick of retrain/seeds)
# with the recorded state put back every RESET steps instead of 10, into
# retrain/pilot/erasing-LAYERSlayers-seedSEED-resetRESET-sm2sm-ar: LAYERS SEED RESET. The
# question: does a 10-step (200 ms) free run keep the model from living through its own start
# from rest (the shipped models began their first stroke too early)? Run on the erasing
# demonstrations before the person's fix (README, eighth sitting: it was the demonstrations).
erasing_ar_reset() {
    local layers=$1 seed=$2 reset=$3
    local from="retrain/seeds/erasing-${layers}layers-seed$seed-sm2sm-wo-ar.pt"
    [[ $seed == 1 ]] && from="retrain/seeds/erasing-${layers}layers-sm2sm-wo-ar.pt"
    erasing_ar_pilot "$layers" "$seed" "$from" "erasing-${layers}layers-seed$seed-reset$reset" 150 "$reset"
}
first="sm2sm-wo-ar sm2sm-ar"
rest="s2m-wo-ar s2s-wo-ar s2s-ar"
# pilot-writing-strokes' name and options (sets `letter`, `name`, `tf_name` and `recipe`): LETTER SEED
# START_WEIGHT END_WEIGHT [INPUT_NOISE [FIRST_STEPS_WEIGHT [FIRST_STEPS|- [HISTORY
# [HEIGHT_SHIFT_M]]]]] (FIRST_STEPS -: the default span; HISTORY: --window-history, by default
# trial for A, prime for B; HEIGHT_SHIFT_M: --height-shift-m, default 0).
strokes_recipe() {
    letter=$1
    local seed=$2 start=$3 end=$4 history=${8:-}
    [[ -z $history ]] && history=$([[ $letter == A ]] && echo trial || echo prime)
    recipe=(--t0-windows 30 --stroke-start-weight "$start" --seed "$seed" --window-history "$history")
    name="writing-40letters-$letter-$([[ $history == trial ]] && echo long-history || echo long-t0)-stroke$start"
    [[ $end != 1 ]] && name+="-end$end" && recipe+=(--stroke-end-weight "$end")
    [[ $seed != 1 ]] && name+="-seed$seed"
    [[ -n ${5:-} && $5 != 0 ]] && name+="-noise$5" && recipe+=(--input-noise "$5")
    [[ -n ${6:-} ]] && name+="-first$6" && recipe+=(--first-steps-weight "$6")
    [[ -n ${7:-} && $7 != - ]] && name+="x$7" && recipe+=(--first-steps "$7")
    [[ -n ${9:-} && $9 != 0 ]] && name+="-hs$9" && recipe+=(--height-shift-m "$9")
    [[ -n ${10:-} && ${10} != shift ]] && name+="-t0${10}" && recipe+=(--height-shift-t0 "${10}")
    # SELECT_SPLIT=writing-heights: snapshots scored on every height the protocol does not use.
    # TF_SPLIT=NAME (an AR line): the teacher-forcing run it starts from was picked on NAME
    # (default: SELECT_SPLIT), so its checkpoint is tf_name's.
    local tf_split=${TF_SPLIT:-${SELECT_SPLIT:-writing-between}}
    tf_name=$name
    [[ $tf_split != writing-between ]] && tf_name+="-$tf_split"
    [[ ${SELECT_SPLIT:-writing-between} != writing-between ]] && name+="-$SELECT_SPLIT"
    [[ -n ${TF_SPLIT:-} && $TF_SPLIT != "${SELECT_SPLIT:-writing-between}" ]] && name+="-from-$TF_SPLIT"
    # EPOCHS=N: a teacher-forcing run of N epochs (the cosine schedule spans them) instead of 200.
    [[ ${EPOCHS:-200} != 200 ]] && name+="-ep$EPOCHS" && tf_name+="-ep$EPOCHS"
    # WRITING_DEMOS=DIR[:DIR…]: other recordings of the 40-letter set (absolute paths, e.g.
    # runs/demos/writing-40-dart0.001, recorded with a random torque on the slave's reference);
    # the first folder's name ends the run's name, with "+K" for K more folders.
    if [[ -n ${WRITING_DEMOS:-} ]]; then
        local first=${WRITING_DEMOS%%:*} more tag
        more=$(tr -cd : <<< "$WRITING_DEMOS" | wc -c)
        tag=${first##*/}  # writing-40-dart0.001 → dart0.001; the unperturbed writing-40 stays whole
        tag=${tag#writing-40-}
        name+="-$tag" && tf_name+="-$tag"
        [[ $more -gt 0 ]] && name+="+$more" && tf_name+="+$more"
    fi
    return 0
}
# The whole script is one function, parsed before it runs, and the call and the exit are one
# line, read whole before main starts: bash reads a script by offset, so with `exit` on a line
# of its own an edit made while a job runs had the job read and run a fragment of the new file
# once main returned (seen: a padded test script ran a mid-line fragment).
main() {
case "${1:-}" in
    erasing)
        VARIANTS="$first" bash "$onnx/train-erasing.sh" "$demos/erasing" 2 4
        VARIANTS="$rest" bash "$onnx/train-erasing.sh" "$demos/erasing" 2 4
        ;;
    writing)
        # writing [A|B]: the writing procedure (onnx/train-writing.sh: a model per letter, training
        # seeds WRITING_SEEDS, default 1–5, each variant's seed picked on writing-near) for one
        # letter or both, into retrain/seeds/writing-* and the picks into retrain/writing-*, the
        # proposed pair on 40 letters first. A run that a pilot in retrain/pilot made already with
        # the very same recipe and data is adopted (`train --adopt-from`), not trained again. One
        # letter per core: `run.sh writing A &` and `run.sh writing B &`.
        local letters=${2:-A B} folder
        # The 4-letter set trains hours after the 40-letter one: refuse now if it cannot.
        for folder in "$demos/writing-40" "$demos/writing-4"; do
            [[ -f $folder/index.json ]] || { echo "run.sh writing: no demonstrations in $folder (onnx/train-writing.sh's header has the command that records them)" >&2; return 2; }
        done
        export ADOPT_FROM=retrain/pilot LETTERS=$letters
        VARIANTS="$first" nice -n 15 bash "$onnx/train-writing.sh" "$demos/writing-40" "$demos/writing-4" 40
        VARIANTS="$rest" nice -n 15 bash "$onnx/train-writing.sh" "$demos/writing-40" "$demos/writing-4" 40
        VARIANTS="$first $rest" nice -n 15 bash "$onnx/train-writing.sh" "$demos/writing-40" "$demos/writing-4" 4
        ;;
    pilot-writing)
        # Does the window start matter? The writing models of the procedure (windows from the
        # letter starts) write one letter and stop; this trains letter A's SM2SM with windows
        # from anywhere (the paper's random windows; 10 a batch still from t = 0), same
        # everything else, into retrain/pilot/.
        mkdir -p "$here/pilot"
        cd "$onnx"
        nice -n 15 ../.venv/bin/python -m bilateral_train train --data "$demos/writing-40" --layers 6 --units 50 \
            --window 200 --batch 100 --batches-per-epoch 5 --seed 1 --threads 1 --prime-steps 10 \
            --t0-windows 10 --window-starts any --where letter=A --kind sm2sm --training teacher-forcing \
            --epochs 300 --patience 300 --lr 3e-3 --select-every 20 --select-split writing-between \
            --select-jobs 1 --out retrain/pilot/writing-40letters-A-any-sm2sm-wo-ar.onnx \
            --checkpoint retrain/pilot/writing-40letters-A-any-sm2sm-wo-ar.pt --resume
        ;;
    pilot-writing-b)
        # Letter B draws its stem over and over (README): does AR from scratch, the paper's
        # "many epochs", teach it to remember the stem? Same data and sizes as the procedure.
        mkdir -p "$here/pilot"
        cd "$onnx"
        nice -n 15 ../.venv/bin/python -m bilateral_train train --data "$demos/writing-40" --layers 6 --units 50 \
            --window 200 --batch 100 --batches-per-epoch 5 --seed 1 --threads 1 --prime-steps 10 \
            --t0-windows 10 --window-starts letters --where letter=B --kind sm2sm --training autoregressive \
            --ar-reset-steps 10 --epochs 300 --patience 300 --lr 3e-3 --select-every 20 --select-split writing-between \
            --select-jobs 1 --out retrain/pilot/writing-40letters-B-arscratch-sm2sm-ar.onnx \
            --checkpoint retrain/pilot/writing-40letters-B-arscratch-sm2sm-ar.pt --resume
        ;;
    pilot-writing-b-long)
        # Letter B's models draw the stem again and again. Windows that all start at a letter's
        # start let the LSTM tell the stem from the bowls by the time since its zero state (the
        # stem at 0 s, the bowls at 1.1 s), which a 20 s closed-loop run cannot use. Windows of
        # 8 s (two letters and more) from anywhere leave only the memory of the last stroke.
        long_window_b writing-40letters-B-long-sm2sm-wo-ar --training teacher-forcing \
            --epochs 200 --patience 200 --lr 3e-3 --select-every 20
        ;;
    pilot-writing-b-long-ar)
        # AR from that pick, on the same 8 s windows from anywhere (after pilot-writing-b-long).
        long_window_b writing-40letters-B-long-sm2sm-ar --training autoregressive --ar-reset-steps 10 \
            --epochs 100 --patience 100 --lr 1e-4 --select-every 10 \
            --init-from retrain/pilot/writing-40letters-B-long-sm2sm-wo-ar.pt
        ;;
    pilot-writing-b-long-ar60)
        # The same AR with a free run of 1.2 s, longer than the pen lift (≈ 0.6 s): the 10-step
        # free run of pilot-writing-b-long-ar washed the stroke memory out.
        long_window_b writing-40letters-B-long-ar60-sm2sm-ar --training autoregressive --ar-reset-steps 60 \
            --epochs 100 --patience 100 --lr 1e-4 --select-every 10 \
            --init-from retrain/pilot/writing-40letters-B-long-sm2sm-wo-ar.pt
        ;;
    pilot-writing-b-long-t0)
        # pilot-writing-b-long remembers the strokes across the lift but starts with the bowls
        # from rest: 10 windows a batch from t = 0 are its only view of the rest before the
        # first stem. The same run with 30 a batch from t = 0, nothing else changed.
        long_window_b writing-40letters-B-long-t0-sm2sm-wo-ar --training teacher-forcing \
            --epochs 200 --patience 200 --lr 3e-3 --select-every 20 --t0-windows 30
        ;;
    pilot-writing-b-full-t0)
        # The letter-B models carry no memory of the last stroke across the pen lift (the t0
        # pick alternates stem and bowls in 26 of 61 pairs; ninth sitting): every window
        # a whole trial from t = 0, as closed loop sees it (14.8 s, seven lifts), a batch of
        # the 28 training trials.
        long_window_b writing-40letters-B-full-t0-sm2sm-wo-ar --training teacher-forcing \
            --epochs 200 --patience 200 --lr 3e-3 --select-every 10 --window 740 --batch 28 \
            --t0-windows 28
        ;;
    pilot-writing-a-full-t0)
        # The same for letter A (30 training trials).
        long_window A writing-40letters-A-full-t0-sm2sm-wo-ar --training teacher-forcing \
            --epochs 200 --patience 200 --lr 3e-3 --select-every 10 --window 740 --batch 30 \
            --t0-windows 30
        ;;
    pilot-writing-b-long-t0-select10)
        # The same training run as pilot-writing-b-long-t0 (same seed: bit for bit), scored
        # every 10 epochs with the secondary measure that counts correct letters wherever they
        # begin: does the finer measure pick a snapshot that writes letters?
        long_window_b writing-40letters-B-long-t0-select10-sm2sm-wo-ar --training teacher-forcing \
            --epochs 200 --patience 200 --lr 3e-3 --select-every 10 --t0-windows 30
        ;;
    pilot-writing-b-long-t0-order)
        # The same training run as pilot-writing-b-long-t0-select10 (same seed: bit for bit),
        # scored with the secondary measure that weighs the stroke order kept (2026-12-23): does
        # any snapshot of it keep B's order better than the 26 of 61 pairs of its old pick?
        long_window_b writing-40letters-B-long-t0-order-sm2sm-wo-ar --training teacher-forcing \
            --epochs 200 --patience 200 --lr 3e-3 --select-every 10 --t0-windows 30
        ;;
    pilot-writing-b-long-t0-stroke5)
        # The run of pilot-writing-b-long-t0-order with the steps around every stroke's start
        # after a pen lift weighing 5 times in the loss (--stroke-start-weight, 2026-12-23):
        # teacher forcing shows which stroke follows one step after the pen lands, so the
        # memory that must choose it gets almost no error signal. Does B keep its order then?
        long_window_b writing-40letters-B-long-t0-stroke5-sm2sm-wo-ar --training teacher-forcing \
            --epochs 200 --patience 200 --lr 3e-3 --select-every 10 --t0-windows 30 --stroke-start-weight 5
        ;;
    pilot-writing-b-long-t0-stroke5-seed2)
        # pilot-writing-b-long-t0-stroke5 with training seed 2 (the last --seed wins): is the
        # stroke order it keeps the weighting's or one seed's luck?
        long_window_b writing-40letters-B-long-t0-stroke5-seed2-sm2sm-wo-ar --training teacher-forcing \
            --epochs 200 --patience 200 --lr 3e-3 --select-every 10 --t0-windows 30 --stroke-start-weight 5 --seed 2
        ;;
    pilot-writing-b-long-t0-stroke5-ar)
        # The procedure's AR phase (60 epochs at 1e-4) from that run's closed-loop pick, the
        # stroke starts still weighing 5 times.
        long_window_b writing-40letters-B-long-t0-stroke5-sm2sm-ar --training autoregressive --ar-reset-steps 10 \
            --epochs 60 --patience 60 --lr 1e-4 --select-every 10 --t0-windows 30 --stroke-start-weight 5 \
            --init-from retrain/pilot/writing-40letters-B-long-t0-stroke5-sm2sm-wo-ar.pt
        ;;
    pilot-writing-a-long-history-stroke5)
        # Letter A's recipe (pilot-writing-a-long-history-order) with the stroke starts weighing
        # 5 times: A's legs start from the same apex, so which leg comes next is the same
        # memory across a lift.
        long_window A writing-40letters-A-long-history-stroke5-sm2sm-wo-ar --training teacher-forcing \
            --epochs 200 --patience 200 --lr 3e-3 --select-every 10 --t0-windows 30 --window-history trial \
            --stroke-start-weight 5
        ;;
    pilot-writing-a-long-history-stroke5-seed2)
        # pilot-writing-a-long-history-stroke5 with training seed 2.
        long_window A writing-40letters-A-long-history-stroke5-seed2-sm2sm-wo-ar --training teacher-forcing \
            --epochs 200 --patience 200 --lr 3e-3 --select-every 10 --t0-windows 30 --window-history trial \
            --stroke-start-weight 5 --seed 2
        ;;
    pilot-writing-a-long-history-stroke5-seed3)
        # pilot-writing-a-long-history-stroke5 with training seed 3.
        long_window A writing-40letters-A-long-history-stroke5-seed3-sm2sm-wo-ar --training teacher-forcing \
            --epochs 200 --patience 200 --lr 3e-3 --select-every 10 --t0-windows 30 --window-history trial \
            --stroke-start-weight 5 --seed 3
        ;;
    pilot-writing-b-long-t0-stroke5-seed3)
        # pilot-writing-b-long-t0-stroke5 with training seed 3.
        long_window_b writing-40letters-B-long-t0-stroke5-seed3-sm2sm-wo-ar --training teacher-forcing \
            --epochs 200 --patience 200 --lr 3e-3 --select-every 10 --t0-windows 30 --stroke-start-weight 5 --seed 3
        ;;
    record-writing-perturbed)
        # record-writing-perturbed RMS_NM [SEED]: the 40-letter writing set as runs/demos/writing-40
        # (66 trials from seed 1) recorded with a random torque of RMS_NM rms per joint (0.2 s
        # correlation) on the slave's reference ([controller] teleop_slave_perturbation_nm,
        # docs/demonstrations.md), into runs/demos/writing-40-dartRMS_NM; with SEED, 66 more
        # attempts from SEED into runs/demos/writing-40-dartRMS_NM-sSEED (the person fails more
        # often when perturbed). Train on them with WRITING_DEMOS=DIR[:DIR] before a pilot line.
        local rms=$2 out="$demos/writing-40-dart$2${3:+-s$3}"
        [[ -f $out/index.json ]] && { echo "$out: recorded already"; return 0; }
        mkdir -p "$demos"
        printf '[controller]\nteleop_slave_perturbation_nm = %s\nteleop_slave_perturbation_time_s = 0.2\n' "$rms" \
            > "$demos/writing-40-dart$rms.toml"
        "$onnx/../target/release/bilateral" --config "$demos/writing-40-dart$rms.toml" teleop --task writing \
            --trials 66 --seed "${3:-1}" --out "$out"
        ;;
    pilot-writing-strokes)
        # A letter's stroke-weighted recipe (A: pilot-writing-a-long-history-stroke5, B:
        # pilot-writing-b-long-t0-stroke5) with another training seed and stroke weights:
        # LETTER SEED START_WEIGHT END_WEIGHT [INPUT_NOISE [FIRST_STEPS_WEIGHT [FIRST_STEPS|-
        # [HISTORY [HEIGHT_SHIFT_M [HEIGHT_SHIFT_T0]]]]]] (END_WEIGHT 1: the ends weigh like any
        # step; INPUT_NOISE 0: none; HEIGHT_SHIFT_T0 keep: the t = 0 windows stay unshifted).
        strokes_recipe "${@:2}"
        long_window "$letter" "$name-sm2sm-wo-ar" --training teacher-forcing --epochs "${EPOCHS:-200}" \
            --patience "${EPOCHS:-200}" --lr 3e-3 --select-every 10 "${recipe[@]}"
        ;;
    pilot-writing-strokes-smooth)
        # pilot-writing-strokes-smooth SIGMA LETTER SEED START_WEIGHT END_WEIGHT [NOISE …]: that
        # pilot-writing-strokes run on master torques smoothed by a Gaussian of SIGMA s (the hand's
        # tremor, a fifth of τm2's variance at 5–15 Hz, cannot be predicted step by step; a
        # demonstration replayed with its master torques so smoothed writes the same letters).
        local sigma=$2
        strokes_recipe "${@:3}"
        long_window "$letter" "$name-smooth$sigma-sm2sm-wo-ar" --training teacher-forcing --epochs 200 \
            --patience 200 --lr 3e-3 --select-every 10 "${recipe[@]}" --master-torque-smoothing-s "$sigma"
        ;;
    pilot-writing-strokes-dropout)
        # pilot-writing-strokes-dropout P LETTER SEED START_WEIGHT END_WEIGHT [NOISE …]: that
        # pilot-writing-strokes run with dropout P between the LSTM layers. B seed 2's validation
        # loss rises by 70 % from epoch 120 to 200 while its training loss keeps falling, and it
        # writes at 55 mm alone (not at 35 or 75 mm, where it was trained, nor between).
        local dropout=$2
        strokes_recipe "${@:3}"
        long_window "$letter" "$name-drop$dropout-sm2sm-wo-ar" --training teacher-forcing --epochs 200 \
            --patience 200 --lr 3e-3 --select-every 10 "${recipe[@]}" --dropout "$dropout"
        ;;
    pilot-writing-strokes-ar)
        # pilot-writing-strokes-ar LR EPOCHS LETTER SEED START_WEIGHT END_WEIGHT NOISE FIRST_W
        # [FIRST_STEPS|- [HISTORY]]: an AR phase at LR for EPOCHS, scored every 5, from that pilot-writing-
        # strokes run's closed-loop pick with the same weights and noise. Teacher forcing shows
        # the model the first step of a stroke once it has been taken; free running, the model
        # must commit to the first stroke (B's stem, not its bowls) on its own.
        local lr=$2 epochs=$3
        strokes_recipe "${@:4}"
        long_window "$letter" "$name-ar$lr-sm2sm-ar" --training autoregressive --ar-reset-steps 10 \
            --epochs "$epochs" --patience "$epochs" --lr "$lr" --select-every 5 "${recipe[@]}" \
            --init-from "retrain/pilot/$name-sm2sm-wo-ar.pt"
        ;;
    pilot-writing-strokes-vm)
        # pilot-writing-strokes-vm LR EPOCHS RESET LETTER SEED START_WEIGHT END_WEIGHT NOISE
        # FIRST_W [FIRST_STEPS|- [HISTORY]]: an AR phase that feeds back the predicted master
        # only (--ar-feedback master: the recorded slave in every step, the model's own virtual
        # master as in closed loop), the recorded state put back every RESET steps, at LR for
        # EPOCHS, scored every 5, from that pilot-writing-strokes run's closed-loop pick.
        local lr=$2 epochs=$3 reset=$4
        strokes_recipe "${@:5}"
        long_window "$letter" "$name-vm$lr-r$reset-sm2sm-ar" --training autoregressive --ar-feedback master \
            --ar-reset-steps "$reset" --epochs "$epochs" --patience "$epochs" --lr "$lr" --select-every 5 \
            "${recipe[@]}" --init-from "retrain/pilot/$name-sm2sm-wo-ar.pt"
        ;;
    pilot-writing-strokes-tf)
        # pilot-writing-strokes-tf LR EPOCHS LETTER SEED START_WEIGHT END_WEIGHT NOISE FIRST_W
        # [FIRST_STEPS|- [HISTORY]]: more teacher forcing at LR (cosine to LR / 10) for EPOCHS,
        # scored every 10, from that pilot-writing-strokes run's closed-loop pick with the same
        # weights and noise. B's validation loss still jumps by half between epochs at the end
        # of its 3e-3 run (A's falls smoothly): does a quieter fit hold the letter's geometry
        # at the heights where B misses by millimetres?
        local lr=$2 epochs=$3
        strokes_recipe "${@:4}"
        long_window "$letter" "$name-tf$lr-sm2sm-wo-ar" --training teacher-forcing \
            --epochs "$epochs" --patience "$epochs" --lr "$lr" --select-every 10 "${recipe[@]}" \
            --init-from "retrain/pilot/$name-sm2sm-wo-ar.pt"
        ;;
    pilot-writing-strokes-ar-quiet)
        # pilot-writing-strokes-ar-quiet LR EPOCHS LETTER SEED START_WEIGHT END_WEIGHT NOISE
        # FIRST_W [FIRST_STEPS|- [HISTORY [HEIGHT_SHIFT_M [HEIGHT_SHIFT_T0]]]]: pilot-writing-
        # strokes-ar without the input noise in the AR phase (the start was trained with it): a
        # free run meets its own errors, so does the noise on top make the model hedge (the
        # strokes came out shorter, fifteenth sitting)?
        local lr=$2 epochs=$3
        strokes_recipe "${@:4}"
        long_window "$letter" "$name-ar$lr-quiet-sm2sm-ar" --training autoregressive --ar-reset-steps 10 \
            --epochs "$epochs" --patience "$epochs" --lr "$lr" --select-every 5 "${recipe[@]}" \
            --input-noise 0 --init-from "retrain/pilot/$name-sm2sm-wo-ar.pt"
        ;;
    pilot-writing-strokes-ar-mix)
        # pilot-writing-strokes-ar-mix W LR EPOCHS FEEDBACK LETTER SEED START_WEIGHT END_WEIGHT
        # NOISE FIRST_W [FIRST_STEPS|- [HISTORY [HEIGHT_SHIFT_M [HEIGHT_SHIFT_T0]]]]: an AR phase
        # (FEEDBACK all: the paper's; master: the virtual master alone) whose loss adds the same
        # windows' teacher-forcing loss at weight W (--ar-tf-weight), at LR for EPOCHS, scored
        # every 5, from that pilot-writing-strokes run's closed-loop pick. The free runs' loss
        # alone shortened A's strokes and undid its letters (fifteenth sitting).
        local weight=$2 lr=$3 epochs=$4 feedback=$5 length=""
        [[ $epochs != 40 ]] && length="-e$epochs"  # the fifteenth sitting's runs were 40 epochs
        strokes_recipe "${@:6}"
        long_window "$letter" "$name-ar$lr$length-$feedback-tf$weight-sm2sm-ar" --training autoregressive \
            --ar-reset-steps 10 --ar-feedback "$feedback" --ar-tf-weight "$weight" --epochs "$epochs" \
            --patience "$epochs" --lr "$lr" --select-every 5 "${recipe[@]}" \
            --init-from "retrain/pilot/$tf_name-sm2sm-wo-ar.pt"
        ;;
    pilot-writing-strokes-ar-mix-shift)
        # pilot-writing-strokes-ar-mix-shift M W LR EPOCHS FEEDBACK LETTER SEED START_WEIGHT
        # END_WEIGHT NOISE FIRST_W [FIRST_STEPS|- [HISTORY]]: pilot-writing-strokes-ar-mix from
        # the unshifted teacher-forcing pick, the windows of the AR phase alone moved up or down
        # by up to M metres (--height-shift-m M, the t = 0 windows kept). That AR phase made B
        # write at the three demonstrated heights and at none between (sixteenth sitting).
        local shift=$2 weight=$3 lr=$4 epochs=$5 feedback=$6
        strokes_recipe "${@:7}"
        long_window "$letter" "$name-ar$lr-$feedback-tf$weight-hs$shift-sm2sm-ar" --training autoregressive \
            --ar-reset-steps 10 --ar-feedback "$feedback" --ar-tf-weight "$weight" --epochs "$epochs" \
            --patience "$epochs" --lr "$lr" --select-every 5 "${recipe[@]}" \
            --height-shift-m "$shift" --height-shift-t0 keep --init-from "retrain/pilot/$name-sm2sm-wo-ar.pt"
        ;;
    pilot-writing-strokes-ar-scratch)
        # pilot-writing-strokes-ar-scratch LR EPOCHS LETTER SEED START_WEIGHT END_WEIGHT NOISE
        # FIRST_W [FIRST_STEPS|- [HISTORY [HEIGHT_SHIFT_M [HEIGHT_SHIFT_T0]]]]: autoregressive
        # training from the first epoch (the paper: AR models "required many learning epochs"),
        # at LR (cosine) for EPOCHS, scored every 10, with a pilot-writing-strokes recipe. An AR
        # phase from a teacher-forcing pick undid that pick's letters (fifteenth sitting).
        local lr=$2 epochs=$3
        strokes_recipe "${@:4}"
        long_window "$letter" "$name-scratch-ar$lr-sm2sm-ar" --training autoregressive --ar-reset-steps 10 \
            --epochs "$epochs" --patience "$epochs" --lr "$lr" --select-every 10 "${recipe[@]}"
        ;;
    pilot-writing-a-long-history-stroke10)
        # pilot-writing-a-long-history-stroke5 with the stroke starts weighing 10 times.
        long_window A writing-40letters-A-long-history-stroke10-sm2sm-wo-ar --training teacher-forcing \
            --epochs 200 --patience 200 --lr 3e-3 --select-every 10 --t0-windows 30 --window-history trial \
            --stroke-start-weight 10
        ;;
    pilot-writing-a-long-history-order)
        # The same for pilot-writing-a-long-history-select10 (letter A).
        long_window A writing-40letters-A-long-history-order-sm2sm-wo-ar --training teacher-forcing \
            --epochs 200 --patience 200 --lr 3e-3 --select-every 10 --t0-windows 30 --window-history trial
        ;;
    pilot-writing-a-long-history-select10)
        # The same for pilot-writing-a-long-history (letter A, the left leg first in 3 of 6).
        long_window A writing-40letters-A-long-history-select10-sm2sm-wo-ar --training teacher-forcing \
            --epochs 200 --patience 200 --lr 3e-3 --select-every 10 --t0-windows 30 --window-history trial
        ;;
    pilot-erasing-ar-long)
        # pilot-erasing-ar-long LAYERS SEED EPOCHS, e.g. 2 1 150 and 2 2 150 side by side.
        erasing_ar_long "${2:?layers}" "${3:?seed}" "${4:?epochs}"
        ;;
    pilot-erasing-ar-reset)
        # pilot-erasing-ar-reset LAYERS SEED RESET, e.g. 2 1 25 and 2 2 25 side by side.
        erasing_ar_reset "${2:?layers}" "${3:?seed}" "${4:?reset steps}"
        ;;
    erasing-rest)
        # erasing-rest LAYERS SEED [VARIANTS...]: the erasing procedure (train-erasing.sh) on the
        # demonstrations of the person who holds the eraser still before the first stroke
        # (README, eighth sitting) with training seed SEED, into retrain/rest/seeds/; then
        # `MODELS_DIR=retrain/rest CHECKPOINTS_DIR=retrain/rest onnx/train-erasing-seeds.sh
        # runs/demos/erasing LAYERS` picks each variant's seed on the split.
        mkdir -p "$here/rest/seeds"
        local variants="${*:4}"
        MODELS_DIR=retrain/rest/seeds CHECKPOINTS_DIR=retrain/rest/seeds TRAIN_SEED="${3:?seed}" \
            VARIANTS="${variants:-sm2sm-wo-ar sm2sm-ar s2s-wo-ar s2s-ar s2m-wo-ar}" \
            nice -n 15 bash "$onnx/train-erasing.sh" "$demos/erasing" "${2:?layers}"
        ;;
    erasing-seeds)
        # erasing-seeds LAYERS SEED: the five erasing variants by the procedure
        # (train-erasing.sh) with training seed SEED into retrain/seeds/, seeds 2 and 3 side by
        # side, one per core; then `MODELS_DIR=retrain CHECKPOINTS_DIR=retrain
        # onnx/train-erasing-seeds.sh runs/demos/erasing LAYERS` picks each variant's seed on
        # the selection split into retrain/ (never on the protocol).
        mkdir -p "$here/seeds"
        # The proposed pair first (the seed spread pilots trained seeds 2 and 3 of its
        # teacher-forcing half and seed 2's AR half by this procedure; they are copied here).
        MODELS_DIR=retrain/seeds CHECKPOINTS_DIR=retrain/seeds TRAIN_SEED="${3:?seed}" \
            VARIANTS="sm2sm-wo-ar sm2sm-ar s2s-wo-ar s2s-ar s2m-wo-ar" \
            nice -n 15 bash "$onnx/train-erasing.sh" "$demos/erasing" "${2:?layers}"
        ;;
    pilot-erasing-seed)
        # pilot-erasing-seed LAYERS SEED, e.g. 2 2 and 2 3 side by side, one per core.
        erasing_sm2sm_pilot "${2:?layers}" "${3:?seed}"
        ;;
    drawing-first-touch)
        # drawing-first-touch A|B: the five drawing models by the procedure (train-drawing.sh)
        # on demonstrations whose person first touches the ruler at its pivot, as the paper
        # defines the inclination, into retrain/first-touch/; A and B side by side, one per core
        # (B's S2S teacher forcing is done long before A needs it for S2S-AR). Not the shipped
        # person: `git apply onnx/retrain/first-touch/person.diff`, build, and record
        # runs/demos/drawing with it first (README, eighth sitting: it did worse).
        mkdir -p "$here/first-touch"
        local variants
        case "${2:-}" in
            A) variants="sm2sm-wo-ar sm2sm-ar s2s-ar" ;;
            B) variants="s2s-wo-ar s2m-wo-ar" ;;
            *) echo "drawing-first-touch needs a queue, A or B" >&2; return 2 ;;
        esac
        MODELS_DIR=retrain/first-touch CHECKPOINTS_DIR=retrain/first-touch VARIANTS="$variants" \
            nice -n 15 bash "$onnx/train-drawing.sh" "$demos/drawing"
        ;;
    pilot-drawing-seed2)
        # Drawing SM2SM-AR picked in closed loop draws 88.9 % of the protocol (issue: ≥ 95 %):
        # the same procedure (README, "Made with") with a second training seed.
        drawing_sm2sm_pilot drawing-seed2 2 drawing-offgrid
        ;;
    pilot-writing-b-long-t0-ar)
        # AR from the t0 pick (which writes B after B in stroke order, a little too narrow) at a
        # third of the procedure's rate: at 1e-4 the AR phase unlearned the stroke memory of
        # pilot-writing-b-long; at low rates drawing's AR kept improving for 70+ epochs.
        long_window_b writing-40letters-B-long-t0-ar-sm2sm-ar --training autoregressive --ar-reset-steps 10 \
            --epochs 100 --patience 100 --lr 3e-5 --select-every 10 --t0-windows 30 \
            --init-from retrain/pilot/writing-40letters-B-long-t0-sm2sm-wo-ar.pt
        ;;
    pilot-writing-b-long-t0-ar-free)
        # pilot-writing-b-long-t0-ar-free RESET: AR from the t0 pick (stroke order kept in 26 of
        # 61 pairs) at the procedure's rate with a free run of RESET steps, longer than the
        # pen lift (60: 1.2 s) or than a letter (150: 3 s): does a free run across the lift
        # teach the model which stroke comes next? (ninth sitting)
        local reset="${2:?free-run steps}"
        long_window_b "writing-40letters-B-long-t0-ar$reset-sm2sm-ar" --training autoregressive \
            --ar-reset-steps "$reset" --epochs 100 --patience 100 --lr 1e-4 --select-every 10 \
            --t0-windows 30 --init-from retrain/pilot/writing-40letters-B-long-t0-sm2sm-wo-ar.pt
        ;;
    pilot-writing-s2m-t0)
        # pilot-writing-s2m-t0 A|B: the letter-B t0 recipe for S2M, 100 epochs. The 4-letter S2M
        # models keep their letter's stroke order best of all the shipped ones (80 of 105 pairs
        # for B, 66 of 79 for A; the SM2SM ones far less): does the recipe, with 40 letters, keep
        # it too? (ninth sitting)
        local letter="${2:?letter}"
        long_window "$letter" "writing-40letters-$letter-long-t0-s2m-wo-ar" --kind s2m \
            --training teacher-forcing --epochs 100 --patience 100 --lr 3e-3 --select-every 10 \
            --t0-windows 30
        ;;
    pilot-writing-b-long-t0-seed2)
        # pilot-writing-b-long-t0 with a second training seed (the later --seed wins): is the
        # stroke order from rest the recipe's or the seed's?
        long_window_b writing-40letters-B-long-t0-seed2-sm2sm-wo-ar --training teacher-forcing \
            --epochs 200 --patience 200 --lr 3e-3 --select-every 20 --t0-windows 30 --seed 2
        ;;
    pilot-writing-a-long-t0)
        # pilot-writing-b-long-t0 starts letter B with its stem and writes B after B in stroke
        # order (too narrow to pass): the same recipe for letter A.
        long_window A writing-40letters-A-long-t0-sm2sm-wo-ar --training teacher-forcing \
            --epochs 200 --patience 200 --lr 3e-3 --select-every 20 --t0-windows 30
        ;;
    pilot-writing-a-long-history)
        # pilot-writing-a-long-t0 starts A with the right leg: a window that begins mid-trial
        # after the pause at the top (before the second leg) starts from zeros and its P steps
        # of rest, as t = 0 does. Here every window starts from its trial's state before it.
        long_window A writing-40letters-A-long-history-sm2sm-wo-ar --training teacher-forcing \
            --epochs 200 --patience 200 --lr 3e-3 --select-every 20 --t0-windows 30 --window-history trial
        ;;
    pilot-writing-b-long-history)
        # pilot-writing-b-long-t0 (stem first, B after B, too small) with every window starting
        # from its trial's state before it, as pilot-writing-a-long-history.
        long_window_b writing-40letters-B-long-history-sm2sm-wo-ar --training teacher-forcing \
            --epochs 200 --patience 200 --lr 3e-3 --select-every 20 --t0-windows 30 --window-history trial
        ;;
    pilot-drawing-noise)
        # Seed 1's procedure (the shipped drawing SM2SM pair) with the training windows' inputs
        # perturbed (--input-noise SIGMA, both phases): does learning to steer back from a little
        # off the demonstrations carry the ruler-following to −30° and 80°?
        drawing_sm2sm_pilot "drawing-noise$2" 1 drawing-offgrid --input-noise "$2"
        ;;
    pilot-drawing-ends)
        # Seed 1's procedure selected on a split weighted to the ends of the range (drawing-ends:
        # −35 … −5° and 55 … 85°), where its protocol misses are; training is the same.
        drawing_sm2sm_pilot drawing-ends 1 drawing-ends
        ;;
    pilot-drawing-vm)
        # pilot-drawing-vm LR EPOCHS RESET: the shipped SM2SM-AR's AR phase (from the same
        # teacher-forcing pick, on the same split) feeding back the predicted master only
        # (--ar-feedback master), the recorded state put back every RESET steps.
        local lr=$2 epochs=$3 reset=$4
        mkdir -p "$here/pilot"
        cd "$onnx"
        nice -n 15 ../.venv/bin/python -m bilateral_train train --data "$demos/drawing" --layers 6 --units 50 \
            --window 150 --batch 100 --seed 1 --threads 1 --prime-steps 10 --t0-windows 10 --select-jobs 1 \
            --kind sm2sm --select-split drawing-offgrid --training autoregressive --ar-feedback master \
            --ar-reset-steps "$reset" --epochs "$epochs" --patience "$epochs" --lr "$lr" --select-every 5 \
            --init-from retrain/drawing-sm2sm-wo-ar.pt \
            --out "retrain/pilot/drawing-vm$lr-r$reset-sm2sm-ar.onnx" \
            --checkpoint "retrain/pilot/drawing-vm$lr-r$reset-sm2sm-ar.pt" --resume
        ;;
    pilot-drawing-ar-long)
        # AR for longer at a lower rate from seed 1's teacher-forcing pick (the shipped retrain's
        # start), selected on the ends-weighted split.
        mkdir -p "$here/pilot"
        cd "$onnx"
        nice -n 15 ../.venv/bin/python -m bilateral_train train --data "$demos/drawing" --layers 6 --units 50 \
            --window 150 --batch 100 --seed 1 --threads 1 --prime-steps 10 --t0-windows 10 --select-jobs 1 \
            --kind sm2sm --select-split drawing-ends --training autoregressive \
            --ar-reset-steps 10 --epochs 150 --patience 150 --lr 5e-5 --select-every 10 \
            --init-from retrain/drawing-sm2sm-wo-ar.pt \
            --out retrain/pilot/drawing-ar-long-sm2sm-ar.onnx --checkpoint retrain/pilot/drawing-ar-long-sm2sm-ar.pt --resume
        ;;
    pilot-writing-4-end)
        # pilot-writing-4-end EPOCH [LETTERS [VARIANTS]]: the writing procedure's 4-letter set with
        # its teacher forcing ended at EPOCH of the 400-epoch schedule (WRITING_TF_END_4, `train
        # --end-at`), into retrain/pilot/endEPOCH/ (the runs in seeds/, the picks beside them): the
        # budget lever of the twenty-fourth sitting. A run paused at EPOCH there is finished there.
        local end=${2:?pilot-writing-4-end needs the epoch, e.g. 300}
        MODELS_DIR="retrain/pilot/end$end" CHECKPOINTS_DIR="retrain/pilot/end$end" WRITING_TF_END_4=$end \
            LETTERS="${3:-A B}" VARIANTS="${4:-$first $rest}" \
            nice -n 15 bash "$onnx/train-writing.sh" "$demos/writing-40" "$demos/writing-4" 4
        ;;
    pilot-writing-extra)
        # pilot-writing-extra TAG LETTER SEED OPTION...: the writing procedure's SM2SM pair for
        # LETTER on 40 letters with training seed SEED and OPTIONs added to its recipe
        # (WRITING_EXTRA), into retrain/pilot/TAG/ (runs in seeds/, the pick beside them).
        local tag=${2:?pilot-writing-extra needs TAG LETTER SEED OPTION...} letter=${3:?} seed=${4:?}
        shift 4
        MODELS_DIR="retrain/pilot/$tag" CHECKPOINTS_DIR="retrain/pilot/$tag" WRITING_SEEDS=$seed LETTERS=$letter \
            VARIANTS="sm2sm-wo-ar sm2sm-ar" WRITING_EXTRA="$*" \
            nice -n 15 bash "$onnx/train-writing.sh" "$demos/writing-40" "$demos/writing-4" 40
        ;;
    score-writing-five)
        # score-writing-five NAME|PATH.onnx: a pilot's writing model (retrain/pilot/NAME.onnx, or
        # any model file) on the protocol (55 and 65 mm, 3 trials each) with five evaluation seed
        # sets, 1… (the protocol's), 2001…, 4001…, 6001… and 8001… (none used by any selection),
        # into runs/pilot-eval/NAME-sSEED; prints the successes per set and per height. What a
        # pilot's "protocol, 30 trials" in README.md is. Resumes as `bilateral eval` does.
        local name=${2:?score-writing-five needs the NAME of retrain/pilot/NAME.onnx} seed sets=(1 2001 4001 6001 8001) out=() model
        model=$here/pilot/$name.onnx
        [[ $name == *.onnx ]] && model=$(realpath -m "$name") && name=$(basename "$name" .onnx)
        [[ -f $model ]] || { echo "score-writing-five: no model $model" >&2; return 2; }
        for seed in "${sets[@]}"; do
            out+=("$onnx/../runs/pilot-eval/$name-s$seed")
            RUST_LOG=warn "$onnx/../target/release/bilateral" eval --task writing --model "$model" \
                --seed "$seed" --out "${out[-1]}" > /dev/null
        done
        # The counts are `bilateral eval`'s own (results.json: a trial lost to a refused
        # prediction or a dead process counts as a failure there and is named here).
        python3 - "${out[@]}" <<'PY'
import json, pathlib, sys
per_set, per_height, errors, passed_all, total_all = [], {}, [], 0, 0
for folder in sys.argv[1:]:
    (model,) = json.loads((pathlib.Path(folder) / "results.json").read_text())["models"]
    for condition, passed, total in model["by_condition"]:
        height = dict(kv.split("=") for kv in condition.split(","))["height"]
        p, t = per_height.get(height, (0, 0))
        per_height[height] = (p + passed, t + total)
    per_set.append(f"{model['successes']}/{model['trials']}")
    passed_all, total_all = passed_all + model["successes"], total_all + model["trials"]
    if model["run_errors"]:
        errors.append(f"{folder}: {model['run_errors']} trials lost (results.json)")
print("per seed set (1, 2001, 4001, 6001, 8001):", ", ".join(per_set), f"all {passed_all}/{total_all};",
      " / ".join(f"{h} mm {p}/{t}" for h, (p, t) in sorted(per_height.items())))
if errors:
    print(*errors, sep="\n", file=sys.stderr)
PY
        ;;
    ship-writing)
        # ship-writing EVAL_DIR: ships the writing procedure's picks made since the last ship
        # (retrain/writing-* whose .train.json differs from onnx/models'), sweeps the protocol
        # again for them into EVAL_DIR (a new folder: all twenty; the other models' finished
        # trials in an earlier sweep's folder are kept;
        # `bilateral eval` refuses a folder of another model file, so a shipped model's folder
        # goes first), copies the tables and the picture into docs/results/writing and prints
        # the procedure's budget. The README tables and the comparison with the paper are
        # written by hand from results.md.
        local eval_dir=${2:?ship-writing needs the sweep folder, e.g. runs/eval-writing-1225} record name ext
        local shipped=() kept=() results="$onnx/../docs/results/writing" bilateral="$onnx/../target/release/bilateral"
        [[ -x $bilateral ]] || { echo "ship-writing: build first: cargo build --release (no $bilateral)" >&2; return 2; }
        for record in "$here"/writing-*.train.json; do
            name=$(basename "$record" .train.json)
            if cmp -s "$record" "$onnx/models/$name.train.json"; then kept+=("$name"); continue; fi
            for ext in onnx train.json loss.png; do cp "$here/$name.$ext" "$onnx/models/$name.$ext"; done
            rm -rf "${eval_dir:?}/$name"
            shipped+=("$name")
        done
        echo "ship-writing: shipped ${#shipped[@]}: ${shipped[*]:-none}; unchanged ${#kept[@]}: ${kept[*]:-none}"
        RUST_LOG=warn "$bilateral" eval --task writing --trials 3 --seed 1 --out "$eval_dir"
        for ext in results.md results.json letters.png; do cp "$eval_dir/$ext" "$results/$ext"; done
        echo "ship-writing: $results/results.md updated; the procedure's budget, as raced:"
        main budget-raced retrain/seeds/writing-
        ;;
    budget-raced)
        # budget-raced [PREFIX]: what a raced procedure costs as it runs (`budget` on each race's
        # record PREFIX*.race.json, its survivors' runs and their AR runs; a loser counts to the
        # round only, also where it was trained on before the race existed). Exact for such a
        # loser too: a seed that goes on past its pause is, weight for weight, the run trained
        # without one (tests/test_race.py). PREFIX: retrain/seeds/writing- (the default) or
        # retrain/rest/seeds/erasing- (the erasing seed race, train-erasing-seeds.sh).
        cd "$onnx"
        local records
        mapfile -t records < <(python3 - "${2:-retrain/seeds/writing-}" <<'PY'
import json, pathlib, sys
prefix = pathlib.Path(sys.argv[1])
for race in sorted(prefix.parent.glob(prefix.name + "*.race.json")):
    print(race)
    tf_variant = "-".join(race.name.removesuffix(".race.json").rsplit("-", 3)[-3:])
    ar_variant = {"sm2sm-wo-ar": "sm2sm-ar", "s2s-wo-ar": "s2s-ar"}.get(tf_variant)
    for run in json.loads(race.read_text())["runs"]:
        if run["survives"]:
            record = run["run"].removesuffix(".pt").removesuffix(".train.json") + ".train.json"
            for path in [record] + ([record.replace(tf_variant, ar_variant)] if ar_variant else []):
                if pathlib.Path(path).exists():
                    print(path)
                else:
                    print(f"budget-raced: {path} is still training, not counted", file=sys.stderr)
PY
        )
        ../.venv/bin/python -m bilateral_train budget "${records[@]}"
        ;;
    help | -h | --help) sed -n '/^# Usage:/,/^set -euo pipefail/p' "$0" | sed '$d; s/^# \{0,1\}//' ;;
    *) echo "$0: unknown command '${1:-}'; \`$0 help\` lists the commands" >&2; exit 2 ;;
esac
}
main "$@"; exit
