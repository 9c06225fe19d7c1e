# shellcheck shell=bash
# The caller defines the arrays `common` (data, network and window options), `tf` and `ar`
# (the teacher-forcing and autoregressive recipes) and `select_tf`, `select_ar` (closed-loop
# selection: --select-every N --select-split NAME) before calling, and may define `ar_sm2sm`
# (options of the SM2SM-AR run alone, e.g. --ar-feedback master); they are read here.
# shellcheck disable=SC2154
# Sourced by onnx/train-{drawing,erasing,writing}.sh: one resumable training run per model.
# model NAME ARGS...: skips NAME when models/NAME.onnx and its .train.json exist, else trains
# (or resumes from checkpoints/NAME.pt) with "${common[@]}" ARGS. Run from onnx/.
# SELECT_JOBS (default 2): closed-loop trials run at once per model; train-all.sh, which runs
# two models at a time, sets 1 so that no more than 2 trial processes run.
# MODELS_DIR (default models) and CHECKPOINTS_DIR (default checkpoints), relative to onnx/: where
# the models and their checkpoints go (a retrain beside the shipped set: MODELS_DIR=retrain).
# ADOPT_FROM (a folder, relative to onnx/): a run not yet begun takes over a finished run there made
# by the very same recipe and data (`train --adopt-from`, e.g. a pilot the procedure repeats).
# VARIANTS (default all five, in the order the warm starts need): which of five_variants to
# train, e.g. VARIANTS="sm2sm-wo-ar sm2sm-ar".
model() {
    local name="$1"
    shift
    local models="${MODELS_DIR:-models}" checkpoints="${CHECKPOINTS_DIR:-checkpoints}"
    if [[ -f "$models/$name.onnx" && -f "$models/$name.train.json" ]]; then
        echo "$name: done already ($models/$name.onnx)"
        return
    fi
    local t0=$SECONDS adopt=()
    [[ -n ${ADOPT_FROM:-} ]] && adopt=(--adopt-from "$ADOPT_FROM")
    ../.venv/bin/python -m bilateral_train train "${common[@]}" "$@" "${adopt[@]}" \
        --select-jobs "${SELECT_JOBS:-2}" --out "$models/$name.onnx" --checkpoint "$checkpoints/$name.pt" --resume
    echo "$name: trained in $((SECONDS - t0)) s"
}

# The paper's five variants, all by one procedure (issue 14): teacher forcing with closed-loop
# selection, then the AR models from the teacher-forcing run's closed-loop pick (--init-from
# loads the pick where the run selected in closed loop), selected the same way; the S2S
# variants too. The order is the one the warm starts need.
five_variants() {
    local prefix="$1" checkpoints="${CHECKPOINTS_DIR:-checkpoints}" variant
    for variant in ${VARIANTS:-s2s-wo-ar s2m-wo-ar sm2sm-wo-ar s2s-ar sm2sm-ar}; do
        case "$variant" in
            s2s-wo-ar) model "$prefix-s2s-wo-ar" --kind s2s "${tf[@]}" "${select_tf[@]}" ;;
            s2m-wo-ar) model "$prefix-s2m-wo-ar" --kind s2m "${tf[@]}" "${select_tf[@]}" ;;
            sm2sm-wo-ar) model "$prefix-sm2sm-wo-ar" --kind sm2sm "${tf[@]}" "${select_tf[@]}" ;;
            s2s-ar) model "$prefix-s2s-ar" --kind s2s "${ar[@]}" "${select_ar[@]}" \
                --init-from "$checkpoints/$prefix-s2s-wo-ar.pt" ;;
            sm2sm-ar) model "$prefix-sm2sm-ar" --kind sm2sm "${ar[@]}" ${ar_sm2sm[@]+"${ar_sm2sm[@]}"} "${select_ar[@]}" \
                --init-from "$checkpoints/$prefix-sm2sm-wo-ar.pt" ;;
            *) echo "VARIANTS: unknown variant '$variant'" >&2; return 2 ;;
        esac
    done
}

# pick_seeds PREFIX SEED...: for each of VARIANTS, the training seed whose closed-loop pick
# scores best on the split (`pick-seed`: successes, then the secondary measure, then the
# validation loss; never the protocol), from MODELS_DIR/seeds/PREFIX[-seedS]-VARIANT (seed 1
# without the suffix) to MODELS_DIR/PREFIX-VARIANT.{onnx,train.json,loss.png}.
pick_seeds() {
    local prefix="$1" models="${MODELS_DIR:-models}" variant seed suffix records
    shift
    for variant in ${VARIANTS:-s2s-wo-ar s2m-wo-ar sm2sm-wo-ar s2s-ar sm2sm-ar}; do
        records=()
        for seed in "$@"; do
            suffix=""
            [[ $seed == 1 ]] || suffix="-seed$seed"
            records+=("$models/seeds/$prefix$suffix-$variant.train.json")
        done
        echo "$prefix-$variant: the seed picked on the split"
        ../.venv/bin/python -m bilateral_train pick-seed "${records[@]}" --out "$models/$prefix-$variant.onnx"
    done
}
