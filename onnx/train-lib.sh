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
# variants too. The order is the one the warm starts need. five_variants PREFIX [OPTION...]:
# the OPTIONs go to the teacher-forcing runs (e.g. --pause-at R, a seed race's round).
five_variants() {
    local prefix="$1" checkpoints="${CHECKPOINTS_DIR:-checkpoints}" variant
    shift
    for variant in ${VARIANTS:-s2s-wo-ar s2m-wo-ar sm2sm-wo-ar s2s-ar sm2sm-ar}; do
        case "$variant" in
            s2s-wo-ar) model "$prefix-s2s-wo-ar" --kind s2s "${tf[@]}" "${select_tf[@]}" "$@" ;;
            s2m-wo-ar) model "$prefix-s2m-wo-ar" --kind s2m "${tf[@]}" "${select_tf[@]}" "$@" ;;
            sm2sm-wo-ar) model "$prefix-sm2sm-wo-ar" --kind sm2sm "${tf[@]}" "${select_tf[@]}" "$@" ;;
            s2s-ar) model "$prefix-s2s-ar" --kind s2s "${ar[@]}" "${select_ar[@]}" \
                --init-from "$checkpoints/$prefix-s2s-wo-ar.pt" ;;
            sm2sm-ar) model "$prefix-sm2sm-ar" --kind sm2sm "${ar[@]}" ${ar_sm2sm[@]+"${ar_sm2sm[@]}"} "${select_ar[@]}" \
                --init-from "$checkpoints/$prefix-sm2sm-wo-ar.pt" ;;
            *) echo "VARIANTS: unknown variant '$variant'" >&2; return 2 ;;
        esac
    done
}

# seed_name PREFIX SEED: a seed's run name (seed 1 without a suffix, as before the seed sweeps).
seed_name() {
    if [[ $2 == 1 ]]; then echo "$1"; else echo "$1-seed$2"; fi
}

# race_variants PREFIX ROUND KEEP SEED...: each of VARIANTS by a seed race (bilateral_train/race.py):
# a teacher-forcing variant trains every SEED to epoch ROUND (`--pause-at`), races them on the
# split (MODELS_DIR/seeds/PREFIX-VARIANT.race.json), and trains the KEEP that go on to the end;
# an AR variant starts from the picks of its teacher-forcing variant's survivors (that race is
# read again, so it must have run); then the variant's seed is picked among the survivors
# (pick_seeds). With no more seeds than KEEP there is no race: all train to the end. The caller
# defines `common_for_seed SEED`, which sets `common` for that seed.
race_variants() {
    local prefix="$1" round="$2" keep="$3" models="${MODELS_DIR:-models}" checkpoints="${CHECKPOINTS_DIR:-checkpoints}"
    shift 3
    local variant base seed name survivors runs
    for variant in ${VARIANTS:-s2s-wo-ar s2m-wo-ar sm2sm-wo-ar s2s-ar sm2sm-ar}; do
        base="$variant"  # the teacher-forcing variant whose race decides
        [[ $variant == *-wo-ar ]] || base="${variant%-ar}-wo-ar"
        if (($# <= keep)); then
            survivors=("$@")
        else
            if [[ $variant == "$base" ]]; then
                for seed in "$@"; do
                    common_for_seed "$seed"
                    MODELS_DIR="$models/seeds" CHECKPOINTS_DIR="$checkpoints/seeds" VARIANTS="$variant" \
                        five_variants "$(seed_name "$prefix" "$seed")" --pause-at "$round"
                done
            fi
            runs=()
            for seed in "$@"; do
                name="$(seed_name "$prefix" "$seed")-$base"
                if [[ -f $models/seeds/$name.train.json ]]; then
                    runs+=("$models/seeds/$name.train.json")
                else
                    runs+=("$checkpoints/seeds/$name.pt")
                fi
            done
            echo "$prefix-$base: the seed race at epoch $round"
            local result
            result="$(../.venv/bin/python -m bilateral_train race "${runs[@]}" --epoch "$round" --keep "$keep" \
                --out "$models/seeds/$prefix-$base.race.json")"
            echo "$result"
            read -r -a survivors <<<"$(sed -n 's/^survivors: //p' <<<"$result")"
        fi
        for seed in "${survivors[@]}"; do
            common_for_seed "$seed"
            MODELS_DIR="$models/seeds" CHECKPOINTS_DIR="$checkpoints/seeds" VARIANTS="$variant" \
                five_variants "$(seed_name "$prefix" "$seed")"
        done
        MODELS_DIR="$models" VARIANTS="$variant" pick_seeds "$prefix" "${survivors[@]}"
    done
}

# pick_seeds PREFIX SEED...: for each of VARIANTS, the training seed whose closed-loop pick
# scores best on the split (`pick-seed`: successes, then the secondary measure, then the
# validation loss; never the protocol), from MODELS_DIR/seeds/PREFIX[-seedS]-VARIANT (seed 1
# without the suffix) to MODELS_DIR/PREFIX-VARIANT.{onnx,train.json,loss.png}.
pick_seeds() {
    local prefix="$1" models="${MODELS_DIR:-models}" variant seed records
    shift
    for variant in ${VARIANTS:-s2s-wo-ar s2m-wo-ar sm2sm-wo-ar s2s-ar sm2sm-ar}; do
        records=()
        for seed in "$@"; do
            records+=("$models/seeds/$(seed_name "$prefix" "$seed")-$variant.train.json")
        done
        echo "$prefix-$variant: the seed picked on the split"
        ../.venv/bin/python -m bilateral_train pick-seed "${records[@]}" --out "$models/$prefix-$variant.onnx"
    done
}
