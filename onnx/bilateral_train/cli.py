"""Command line: `python -m bilateral_train train|export|inspect|first-command|command-height|stroke-ends|stroke-force|budget|score|pick-seed|race|replay-model …`."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

import torch

from . import command_height, contract, race, stroke_ends, stroke_force
from .budget import BudgetError, table
from .contract import ContractError
from .dataset import DatasetError
from .export import ExportError, export_checkpoint, shipped
from .replay import ReplayError, write_replay
from .seeds import SeedPickError, copy_winner, pick_seed
from .seeds import report as seed_report
from .selection import DEFAULT_BINARY, SPLITS, SelectionError, score_report
from .train import AR_FEEDBACKS, FIRST_STEPS, HEIGHT_SHIFT_T0, LOSSES, WINDOW_HISTORIES, WINDOW_STARTS, ConfigError, Recipe, load_checkpoint, train


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m bilateral_train", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)

    fit = commands.add_parser("train", help="train a policy and export it (onnx/CONTRACT.md)")
    fit.add_argument("--data", type=Path, action="append", required=True,
                     help="demonstration folder with index.json and trial-*/samples.npy (repeatable)")
    fit.add_argument("--where", action="append", default=[], metavar="KEY=VALUE",
                     help="train on the trials whose condition has KEY=VALUE only (repeatable; e.g. letter=A)")
    fit.add_argument("--kind", choices=contract.KINDS, required=True)
    fit.add_argument("--training", choices=contract.TRAININGS, required=True)
    fit.add_argument("--layers", type=int, default=6, help="LSTM layers (default 6)")
    fit.add_argument("--units", type=int, default=50, help="units per LSTM layer (default 50)")
    fit.add_argument("--window", type=int, default=150, help="steps per random window (default 150)")
    fit.add_argument("--batch", type=int, default=100, help="windows per mini-batch (default 100)")
    fit.add_argument("--epochs", type=int, required=True, help="most epochs to train")
    fit.add_argument("--batches-per-epoch", type=int,
                     help="default: as many as cover the training steps once")
    fit.add_argument("--lr", type=float, default=3e-3, help="Adam learning rate at epoch 0 (default 3e-3)")
    fit.add_argument("--lr-end", type=float,
                     help="learning rate at the last epoch, cosine in between (default --lr / 10)")
    fit.add_argument("--patience", type=int, default=40,
                     help="stop after this many epochs without a better validation loss (default 40)")
    fit.add_argument("--clip", type=float, default=1.0, help="gradient norm clip (default 1)")
    fit.add_argument("--ar-reset-steps", type=int, default=contract.DEFAULT_AR_RESET_STEPS,
                     help="autoregressive: put the recorded input back every N steps (default 10)")
    fit.add_argument("--ar-feedback", choices=AR_FEEDBACKS, default="all",
                     help="autoregressive: feed back all of the predicted state between the resets (the "
                          "paper's AR learning, default) or, for sm2sm, the predicted master only, the "
                          "recorded slave in every step, as the model runs in closed loop")
    fit.add_argument("--height-shift-m", type=float, default=0.0, metavar="M",
                     help="move each training window's motion (both arms) up or down by a uniform random "
                          "amount up to M metres, as if the paper stood that much higher or lower: tip "
                          "path, tip velocity and tip force kept (default 0: the recordings as they are)")
    fit.add_argument("--height-shift-t0", choices=HEIGHT_SHIFT_T0, default="shift",
                     help="with --height-shift-m: shift the --t0-windows as well (default) or keep them at "
                          "their recorded height, so the start from rest is learned at the demonstrated "
                          "heights only")
    fit.add_argument("--init-from", type=Path, metavar="CHECKPOINT",
                     help="start from the best weights of another run on the same data and model size "
                          "(e.g. autoregressive after teacher forcing)")
    fit.add_argument("--prime-steps", type=int, default=0, metavar="P",
                     help="feed a trial's first input P times before the first command, in training and "
                          "(bilateral.prime_steps) at run time (default 0; CONTRACT.md, 'Priming')")
    fit.add_argument("--t0-windows", type=int, default=0, metavar="N",
                     help="N windows of every mini-batch start at a trial's t = 0, the training trials in turn "
                          "(default 0: all random)")
    fit.add_argument("--window-starts", choices=WINDOW_STARTS, default="any",
                     help="where random windows start: anywhere (default) or where a letter starts "
                          "(writing; from samples.npy's plan_segment)")
    fit.add_argument("--window-history", choices=WINDOW_HISTORIES, default="prime",
                     help="what a window's LSTM state starts from: zeros and the P steps before it (prime, "
                          "default) or every step of its trial before it, teacher-forced without gradient "
                          "(trial: zeros only at t = 0, as in closed loop)")
    fit.add_argument("--stroke-start-weight", type=float, default=1.0, metavar="W",
                     help="weigh the loss of the steps around every stroke's start after a pen lift W times "
                          "(0.1 s before to 0.3 s after the pen lands; from samples.npy's marking; default 1)")
    fit.add_argument("--stroke-end-weight", type=float, default=1.0, metavar="W",
                     help="weigh the loss of the steps around every stroke's end in a pen lift W times "
                          "(0.2 s before to 0.2 s after the pen leaves the paper; where both spans meet the "
                          "larger weight holds; default 1)")
    fit.add_argument("--first-steps-weight", type=float, default=1.0, metavar="W",
                     help="weigh the loss of every trial's first steps (--first-steps; default 10: 0.2 s) W "
                          "times: the first commands set which way the arm goes from rest (default 1)")
    fit.add_argument("--first-steps", type=int, default=FIRST_STEPS, metavar="N",
                     help=f"how many 20 ms steps from t = 0 --first-steps-weight weighs (default {FIRST_STEPS})")
    fit.add_argument("--ar-tf-weight", type=float, default=0.0, metavar="W",
                     help="autoregressive: add the same windows' teacher-forcing loss at weight W to the free "
                          "runs' loss (default 0: the free runs' alone, the paper's AR learning)")
    fit.add_argument("--loss", choices=LOSSES, default="mse",
                     help="the training loss on the normalised outputs: mse (the paper's, default) or l1, whose "
                          "best answer where the data do not tell when something happens is the median rather "
                          "than the mean (a push that rises at the lift instead of ramping up before it); the "
                          "validation loss stays the MSE")
    fit.add_argument("--input-noise", type=float, default=0.0, metavar="SIGMA",
                     help="add Gaussian noise of this standard deviation (in normalised units: a fraction of "
                          "each value's range over the training set) to every training window's inputs, the "
                          "targets left clean (default 0: none)")
    fit.add_argument("--dropout", type=float, default=0.0, metavar="P",
                     help="dropout of probability P on each LSTM layer's output but the last, while training "
                          "only (the exported graph has none; default 0). A regulariser; on the writing "
                          "recipes 0.2 lost the letters (retrain/README.md, sixteenth sitting)")
    fit.add_argument("--master-torque-smoothing-s", type=float, default=0.0, metavar="SIGMA",
                     help="smooth the recorded master torques (targets, and sm2sm's master inputs) by a zero-phase "
                          "Gaussian of standard deviation SIGMA s before training (default 0: as recorded); the "
                          "hand's tremor in them cannot be predicted, and a demonstration replayed without it "
                          "writes the same letters")
    fit.add_argument("--select-every", type=int, metavar="N",
                     help="closed-loop selection: every N epochs (and at the last) score the weights with the "
                          "real system on --select-split and ship the best-scoring snapshot")
    fit.add_argument("--select-split", choices=sorted(SPLITS),
                     help="the named selection split (bilateral_train/selection.py; disjoint from the reported "
                          "protocol in conditions and seeds)")
    fit.add_argument("--select-binary", type=Path, metavar="BILATERAL",
                     help="the bilateral binary that scores snapshots (default: target/release/bilateral)")
    fit.add_argument("--select-jobs", type=int, default=2,
                     help="conditions of the split run at once (default 2)")
    fit.add_argument("--seed", type=int, default=0)
    fit.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    fit.add_argument("--out", type=Path, required=True, help="the ONNX model to write (…/NAME.onnx)")
    fit.add_argument("--checkpoint", type=Path, help="default: NAME.ckpt.pt beside --out")
    fit.add_argument("--adopt-from", type=Path, metavar="DIR",
                     help="when --checkpoint does not exist yet: take over a finished run in DIR made by this very "
                          "recipe on this data (e.g. a pilot a procedure repeats) instead of training it again")
    fit.add_argument("--resume", action="store_true",
                     help="continue from --checkpoint where it stopped (starts fresh when there is none)")
    fit.add_argument("--stop-after", type=int, metavar="EPOCHS",
                     help="train at most this many epochs in this run, then stop (resume later)")
    fit.add_argument("--pause-at", type=int, metavar="EPOCH",
                     help="stop once the run has trained EPOCH epochs (the schedule stays that of --epochs), "
                          "leaving no model, only the checkpoint: a seed race's round (`race`); resume later")
    fit.add_argument("--end-at", type=int, metavar="EPOCH",
                     help="finish once the run has trained EPOCH epochs (the schedule stays that of --epochs) and "
                          "ship its pick so far; also from a checkpoint paused there (a multiple of --select-every)")

    export = commands.add_parser("export", help="export a checkpoint's best weights again")
    export.add_argument("--checkpoint", type=Path, required=True)
    export.add_argument("--out", type=Path, required=True)

    show = commands.add_parser("inspect", help="print an ONNX model's contract metadata")
    show.add_argument("model", type=Path)

    height = commands.add_parser("command-height",
                                 help="how far above the paper closed-loop trials' commanded tip stands while the pen writes")
    height.add_argument("folders", type=Path, nargs="+", help="trial, set or eval folders (every samples.npy below)")
    height.add_argument("--from-s", type=float, default=3.0, help="from this time in the trial (default 3 s)")
    height.add_argument("--to-s", type=float, default=9.0, help="to this time (default 9 s)")

    ends = commands.add_parser("stroke-ends",
                               help="how far each stroke's ink ends past the slave's position command (mm)")
    ends.add_argument("folders", type=Path, nargs="+", help="trial, set or eval folders (every samples.npy below)")
    ends.add_argument("--strokes", type=int, default=4, help="strokes per trial from its start (default 4)")

    force = commands.add_parser("stroke-force",
                                help="what stops the slave at the first stroke's end: the 4ch law's terms before the lift")
    force.add_argument("folders", type=Path, nargs="+", help="trial, set or eval folders (every samples.npy below)")
    force.add_argument("--model", type=Path,
                       help="on demonstrations: this model's push offline beside the person's, instead")

    first = commands.add_parser("first-command",
                                help="how far a model's first commands are from the held-out demonstrations (mm)")
    first.add_argument("model", type=Path)
    first.add_argument("--data", type=Path, action="append", required=True,
                       help="the demonstration folder(s) the model was trained on (its validation trials are used)")
    first.add_argument("--where", action="append", default=[], metavar="KEY=VALUE")
    first.add_argument("--steps", type=int, default=5, help="steps to report (default 5)")

    budget = commands.add_parser("budget", help="the training time of finished models, as a markdown table")
    budget.add_argument("records", type=Path, nargs="+",
                        help="NAME.train.json files, and NAME.race.json of seed races (their stopped seeds' cost)")

    score = commands.add_parser("score", help="score finished models in closed loop on a named selection split")
    score.add_argument("models", type=Path, nargs="+", help="ONNX models (onnx/CONTRACT.md)")
    score.add_argument("--split", required=True, choices=sorted(SPLITS),
                       help="the selection split (never the reported protocol's conditions or seeds)")
    score.add_argument("--where", action="append", default=[], metavar="KEY=VALUE",
                       help="keep the split's conditions with this key=value, e.g. letter=B for a letter's model")
    score.add_argument("--trials", type=int, help="trials per condition (default: the split's)")
    score.add_argument("--seed", type=int, help="seed of each condition's first trial (default: the split's; at least 10000)")
    score.add_argument("--jobs", type=int, default=2, help="bilateral runs at once (default 2)")
    score.add_argument("--binary", type=Path, default=DEFAULT_BINARY, help="the bilateral executable")

    replay = commands.add_parser("replay-model",
                                 help="a recording as an sm2sm model that replays its master (bilateral run then drives the slave with it)")
    replay.add_argument("samples", type=Path, help="a trial's samples.npy")
    replay.add_argument("--out", type=Path, required=True, help="the .onnx to write")
    replay.add_argument("--task", required=True, choices=contract.TASKS)
    replay.add_argument("--conditions", help="the contract's bilateral.conditions, e.g. letter=B")
    replay.add_argument("--height-shift-m", type=float, default=0.0,
                        help="move the recording up (+) or down as training's --height-shift-m does")
    replay.add_argument("--torque-noise-nm", type=float, default=0.0,
                        help="rms of low-pass Gaussian noise on the master torques, N*m (default none)")
    replay.add_argument("--noise-time-s", type=float, default=0.2, help="its correlation time (default 0.2 s)")
    replay.add_argument("--noise-seed", type=int, default=0)

    seeds = commands.add_parser("pick-seed",
                                help="which training seed of one variant to ship, by its closed-loop split score")
    seeds.add_argument("records", type=Path, nargs="+", help="NAME.train.json of the same recipe, one per seed")
    seeds.add_argument("--out", type=Path, help="copy the winner's .onnx, .train.json and .loss.png to this NAME.onnx")
    contest = commands.add_parser("race", help="a seed race: which training seeds of one variant train on after "
                                               "epoch R, by their closed-loop split score up to R")
    contest.add_argument("runs", type=Path, nargs="+",
                         help="NAME.pt (paused at R) or NAME.train.json (finished) of the same recipe, one per seed")
    contest.add_argument("--epoch", type=int, required=True, help="the round: snapshots up to this epoch count")
    contest.add_argument("--keep", type=int, required=True, help="how many seeds go on")
    contest.add_argument("--out", type=Path, help="write the result to this NAME.race.json")
    return parser


def _inspect(path: Path) -> None:
    meta = contract.check_file(path)
    print(f"{path}: conforms to the model contract {meta['bilateral.contract']}")
    for key in ("kind", "training", "ar_reset_steps", "ar_feedback", "prime_steps", "task", "layers", "units", "step_period_s",
                "epochs", "best_epoch", "val_loss", "selection", "selection_score", "selection_scores",
                "selection_split", "init_from", "seed", "export_max_abs_diff", "dataset"):
        if f"bilateral.{key}" in meta:
            print(f"  {key:<20} {meta[f'bilateral.{key}']}")
    for side in ("input", "output"):
        names = meta[f"bilateral.{side}_layout"].split(",")
        units = meta[f"bilateral.{side}_units"].split(",")
        low = contract.parse_floats(meta[f"bilateral.{side}_min"])
        high = contract.parse_floats(meta[f"bilateral.{side}_max"])
        print(f"  {side} ({len(names)} values, state_{'in' if side == 'input' else 'out'}):")
        print(f"    {'value':<10} {'unit':<6} {'min':>14} {'max':>14}")
        for name, unit, lo, hi in zip(names, units, low, high):
            print(f"    {name:<10} {unit:<6} {lo:>14.6g} {hi:>14.6g}")
    shape = f"[{meta['bilateral.layers']}, 1, {meta['bilateral.units']}]"
    print(f"  h_in, c_in, h_out, c_out: float32 {shape}, zeros at a trial's first step")


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "train":
            torch.set_num_threads(args.threads)
            recipe = Recipe(
                data=tuple(str(d.resolve()) for d in args.data),
                kind=args.kind,
                training=args.training,
                layers=args.layers,
                units=args.units,
                window=args.window,
                batch=args.batch,
                epochs=args.epochs,
                lr=args.lr,
                lr_end=args.lr_end if args.lr_end is not None else args.lr / 10,
                patience=args.patience,
                clip=args.clip,
                seed=args.seed,
                ar_reset_steps=args.ar_reset_steps,
                batches_per_epoch=args.batches_per_epoch,
                init_from=str(args.init_from.resolve()) if args.init_from else None,
                where=tuple(args.where),
                prime_steps=args.prime_steps,
                t0_windows=args.t0_windows,
                window_starts=args.window_starts,
                window_history=args.window_history,
                stroke_start_weight=args.stroke_start_weight,
                stroke_end_weight=args.stroke_end_weight,
                first_steps_weight=args.first_steps_weight,
                first_steps=args.first_steps,
                input_noise=args.input_noise,
                dropout=args.dropout,
                master_torque_smoothing_s=args.master_torque_smoothing_s,
                ar_feedback=args.ar_feedback,
                ar_tf_weight=args.ar_tf_weight,
                loss=args.loss,
                height_shift_m=args.height_shift_m,
                height_shift_t0=args.height_shift_t0,
                select_every=args.select_every,
                select_split=args.select_split,
            )
            if args.out.suffix != ".onnx":
                raise ConfigError(f"--out {args.out}: expected a .onnx file name")
            checkpoint = args.checkpoint or args.out.with_suffix(".ckpt.pt")
            command = "python -m bilateral_train " + shlex.join(sys.argv[1:] if argv is None else argv)
            train(recipe, args.out, checkpoint, args.resume, command, args.stop_after,
                  select_binary=args.select_binary, select_jobs=args.select_jobs, adopt_from=args.adopt_from,
                  pause_at=args.pause_at, end_at=args.end_at)
        elif args.command == "export":
            checkpoint = load_checkpoint(args.checkpoint)
            if checkpoint["best"]["state"] is None:
                raise ConfigError(f"{args.checkpoint}: no epoch finished yet, nothing to export")
            difference = export_checkpoint(checkpoint, args.out)
            what = "closed-loop pick" if (checkpoint.get("selection") or {}).get("pick") else "best validation"
            print(f"wrote {args.out} ({what}, epoch {shipped(checkpoint)['epoch']}; max abs diff {difference:.1e})")
        elif args.command == "first-command":
            from .diagnose import first_command_errors, report
            print(report(first_command_errors(args.model, args.data, args.steps, tuple(args.where))))
        elif args.command == "command-height":
            rows = [command_height.command_height(t, args.from_s, args.to_s)
                    for t in command_height.trial_folders(args.folders)]
            print(command_height.report(rows, args.from_s, args.to_s))
        elif args.command == "stroke-ends":
            trials = [stroke_ends.stroke_ends(t, args.strokes) for t in command_height.trial_folders(args.folders)]
            print(stroke_ends.report(trials, args.strokes))
        elif args.command == "stroke-force":
            folders = command_height.trial_folders(args.folders)
            if args.model:
                print(stroke_force.offline_report(args.model, stroke_force.offline_push(args.model, folders)))
            else:
                print(stroke_force.report([stroke_force.stroke_force(t) for t in folders]))
        elif args.command == "budget":
            print(table(args.records))
        elif args.command == "score":
            print(score_report(args.models, args.split, args.where, binary=args.binary, jobs=args.jobs,
                               trials=args.trials, seed=args.seed))
        elif args.command == "replay-model":
            steps = write_replay(args.samples, args.out, args.task, args.conditions, args.height_shift_m,
                                 args.torque_noise_nm, args.noise_time_s, args.noise_seed)
            print(f"wrote {args.out} ({steps} steps of {args.samples}; replay it for as long as it was "
                  f"recorded: bilateral run --duration-s {steps * 0.02:g} …)")
        elif args.command == "race":
            result = race.race(args.runs, args.epoch, args.keep)
            if args.out:
                race.write(result, args.out)
            print(race.report(result))
        elif args.command == "pick-seed":
            winner, rows = pick_seed(args.records)
            print(seed_report(winner, rows))
            if args.out:
                for path in copy_winner(winner, args.out):
                    print(f"wrote {path}")
        else:
            _inspect(args.model)
    except (ConfigError, DatasetError, ContractError, ExportError, BudgetError, SelectionError,
            SeedPickError, race.RaceError, ReplayError, command_height.CommandHeightError, stroke_ends.StrokeEndsError,
            stroke_force.StrokeForceError) as error:
        print(f"bilateral_train: error: {error}", file=sys.stderr)
        return 2
    return 0
