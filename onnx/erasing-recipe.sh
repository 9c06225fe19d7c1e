# The erasing procedure's options (issue 14), sourced by train-erasing.sh (one training seed)
# and train-erasing-seeds.sh (the seed race), so both train exactly the same runs.
# shellcheck shell=bash disable=SC2034  # common, tf, ar, select_tf and select_ar are read by train-lib.sh
tf=(--training teacher-forcing --epochs 150 --patience 150 --lr 3e-3)
ar=(--training autoregressive --ar-reset-steps 10 --epochs 150 --patience 150 --lr 1e-4)
select_tf=(--select-every 10 --select-split erasing-between)
select_ar=(--select-every 5 --select-split erasing-between)
# erasing_common DEMO LAYERS SEED: the data and network options of one run, in `common`.
erasing_common() {
    common=(--data "$1" --layers "$2" --units 50 --window 300 --batch 100 --seed "$3" --threads 1
        --prime-steps 10 --t0-windows 10)
}
