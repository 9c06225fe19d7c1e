# shellcheck shell=bash
# The caller defines the arrays `common` (data, network and window options), `tf` and `ar`
# (the teacher-forcing and autoregressive recipes) and `select_tf`, `select_ar` (closed-loop
# selection: --select-every N --select-split NAME) before calling; they are read here.
# shellcheck disable=SC2154
# Sourced by onnx/train-{drawing,erasing,writing}.sh: one resumable training run per model.
# model NAME ARGS...: skips NAME when models/NAME.onnx and its .train.json exist, else trains
# (or resumes from checkpoints/NAME.pt) with "${common[@]}" ARGS. Run from onnx/.
# SELECT_JOBS (default 2): closed-loop trials run at once per model; train-all.sh, which runs
# two models at a time, sets 1 so that no more than 2 trial processes run.
model() {
    local name="$1"
    shift
    if [[ -f "models/$name.onnx" && -f "models/$name.train.json" ]]; then
        echo "$name: done already (models/$name.onnx)"
        return
    fi
    local t0=$SECONDS
    ../.venv/bin/python -m bilateral_train train "${common[@]}" "$@" \
        --select-jobs "${SELECT_JOBS:-2}" --out "models/$name.onnx" --checkpoint "checkpoints/$name.pt" --resume
    echo "$name: trained in $((SECONDS - t0)) s"
}

# The paper's five variants, all by one procedure (issue 14): teacher forcing with closed-loop
# selection, then the AR models from the teacher-forcing run's closed-loop pick (--init-from
# loads the pick where the run selected in closed loop), selected the same way; the S2S
# variants too. The order is the one the warm starts need.
five_variants() {
    local prefix="$1"
    model "$prefix-s2s-wo-ar" --kind s2s "${tf[@]}" "${select_tf[@]}"
    model "$prefix-s2m-wo-ar" --kind s2m "${tf[@]}" "${select_tf[@]}"
    model "$prefix-sm2sm-wo-ar" --kind sm2sm "${tf[@]}" "${select_tf[@]}"
    model "$prefix-s2s-ar" --kind s2s "${ar[@]}" "${select_ar[@]}" --init-from "checkpoints/$prefix-s2s-wo-ar.pt"
    model "$prefix-sm2sm-ar" --kind sm2sm "${ar[@]}" "${select_ar[@]}" --init-from "checkpoints/$prefix-sm2sm-wo-ar.pt"
}
