# shellcheck shell=bash
# The caller defines the arrays `common` (data and network options), `tf` and `ar` (the
# teacher-forcing and autoregressive recipes) before calling; they are read here.
# shellcheck disable=SC2154
# Sourced by onnx/train-{drawing,erasing,writing}.sh: one resumable training run per model.
# model NAME ARGS...: skips NAME when models/NAME.onnx and its .train.json exist, else trains
# (or resumes from checkpoints/NAME.pt) with "${common[@]}" ARGS. Run from onnx/.
model() {
    local name="$1"
    shift
    if [[ -f "models/$name.onnx" && -f "models/$name.train.json" ]]; then
        echo "$name: done already (models/$name.onnx)"
        return
    fi
    local t0=$SECONDS
    ../.venv/bin/python -m bilateral_train train "${common[@]}" "$@" \
        --out "models/$name.onnx" --checkpoint "checkpoints/$name.pt" --resume
    echo "$name: trained in $((SECONDS - t0)) s"
}

# The paper's five variants, in the order their warm starts need: the autoregressive models
# start from their teacher-forcing model's best weights (README.md in models/, "AR fine-tuning").
five_variants() {
    local prefix="$1"
    model "$prefix-s2s-wo-ar" --kind s2s "${tf[@]}"
    model "$prefix-s2m-wo-ar" --kind s2m "${tf[@]}"
    model "$prefix-sm2sm-wo-ar" --kind sm2sm "${tf[@]}"
    model "$prefix-s2s-ar" --kind s2s "${ar[@]}" --init-from "checkpoints/$prefix-s2s-wo-ar.pt"
    model "$prefix-sm2sm-ar" --kind sm2sm "${ar[@]}" --init-from "checkpoints/$prefix-sm2sm-wo-ar.pt"
}
