"""Training: random windows, teacher forcing or autoregressive, a run-time-like validation
rollout for early stopping, per-epoch checkpoints that a resumed run continues exactly, and the
record (loss PNG, train JSON) next to the exported model."""

from __future__ import annotations

import json
import math
import os
import random
import tempfile
import time
from collections.abc import Sequence
from dataclasses import MISSING, asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from . import contract
from .adopt import AdoptError, adopt
from .dataset import (Dataset, DatasetError, Normaliser, Trial, downsample, letter_start_records, load_dataset,
                      smooth_master_torque, stroke_end_records, stroke_start_records)
from .export import ExportError, export_checkpoint, export_snapshot, policy_from_checkpoint, shipped
from .kinematics import shift_height
from .model import Policy, rollout
from .selection import (DEFAULT_BINARY, BilateralScorer, Scorer, ScoringUnavailable, SelectionError, Split,
                        better, get_split)

VERIFY_STEPS = 150  # steps of real data kept in the checkpoint for the export's self-check
N_SLAVE = len(contract.SLAVE)
VALIDATION_RESET_STEPS = 10  # s2s validation: the recorded state put back every 200 ms
WINDOW_STARTS = ("any", "letters")
# What a window's LSTM state starts from: "prime", zeros and the P steps before the window (at
# t = 0 the priming copies); "trial", the state after every step of its trial before it,
# teacher-forced without gradient. A closed-loop run starts from zeros only at t = 0, so with
# "prime" a window that begins mid-trial after a pause at rest (the pen back at the top of a
# letter, before its second stroke) looks to the model exactly like t = 0 and teaches it to
# start a letter with the wrong stroke.
WINDOW_HISTORIES = ("prime", "trial")
# The steps before and after a stroke's start that --stroke-start-weight weighs (0.1 s and
# 0.3 s): where the pen lands at a point that more than one stroke starts from (B's stem top),
# the only thing that says which stroke comes next is what the LSTM kept across the lift, and
# teacher forcing shows the answer one step later, so those few steps carry the memory's
# whole error signal.
STROKE_START_STEPS = (5, 15)
# The steps before and after a stroke's end in a lift that --stroke-end-weight weighs (0.2 s
# each side): the writer lifts by 1–6 mm and sometimes brushes the paper again while moving on,
# so a model that lifts a little less than the average keeps inking past the stroke's end,
# and those few steps are where it learns when and how far to lift.
STROKE_END_STEPS = (10, 10)
# The steps from a trial's t = 0 that --first-steps-weight weighs unless --first-steps says
# otherwise (0.2 s): at t = 0 the pen rests where a later stroke starts too, and the first few
# commands set which way the arm goes; in a batch they are a few targets of the t = 0 windows
# among 40 000, and the models fitted them worst (1.5–5.4 mm off at the first step where the
# writer's hand is still). The writer's hand starts moving 0.32–0.35 s after t = 0; a span
# that covers that choice (--first-steps 25: 0.5 s) made letter B start worse, not better
# (onnx/retrain/README.md, twelfth sitting).
FIRST_STEPS = 10
# What an autoregressive rollout feeds back between the resets: "all" of the predicted state (the
# paper's AR learning), or, for sm2sm, only the predicted "master" with the recorded slave in
# every step, which is what the model sees in closed loop (the measured slave and its own
# virtual master). Teacher-forced, an sm2sm model learns to trust its master input, which at run
# time is its own prediction: letter B's virtual master then kept the height of the paper it
# started believing in (z 8 mm above a 65 mm sheet while the pen wrote on it), whatever the
# measured slave said. Fed back the slave too (the paper's AR), it also loses the cue, one step
# after a stroke starts, of which stroke the writer chose, and hedged between B's stem and bowls
# (twelfth sitting). Measured with the master alone fed back (thirteenth sitting): the offline
# gap closes, but the wrong height is held harder, since no demonstration shows a slave whose
# height disagrees with its master's (what did hold it: --height-shift-m below).
AR_FEEDBACKS = ("all", "master")
# --height-shift-m moves each training window's motion up or down by a uniform random amount up
# to this (both arms, kinematics.shift_height), as if the paper stood that much higher or lower.
# The writing and erasing demonstrations are at three heights (35, 55, 75 mm) only, and a model
# can learn them as three separate motions: letter B's virtual master at 65 mm kept the height of
# the 75 mm demonstrations (its tip 8–10 mm above the sheet it wrote on) or of the 55 mm ones,
# with teacher forcing and with AR alike (thirteenth sitting). Shifted windows show it heights in
# between, so the height must be read from the measured slave. Keep the shift under 10 mm and
# the reported unseen heights (45, 65 mm) stay unseen: 55 ± 8 mm covers 47 … 63.
# --height-shift-t0 keep leaves the --t0-windows at their recorded height: shifted, letter B's
# start from rest went wrong even fed the recorded slave (it set off down the stem at 0.15 s
# instead of 0.25 s and stalled 13 mm down it; fourteenth sitting), while the start was never
# what failed at the unseen height.
HEIGHT_SHIFT_T0 = ("shift", "keep")
# The training loss on the normalised outputs: "mse" (the paper's) or "l1", the mean absolute
# error. Where the demonstrations do not tell when something happens, the MSE's best answer is
# the mean over the moments it might: letter A's model raises its push along the leg ~100 ms
# before the person's lift, the push that in closed loop slides the slave past the foot
# (retrain/README.md, twenty-second sitting). The L1's best answer is the median, which stays
# low until the lift is more likely than not, then rises at once.
LOSSES = ("mse", "l1")
MAX_HEIGHT_SHIFT_M = 0.02


class ConfigError(ValueError):
    """Training options that cannot work together, or a checkpoint that does not fit them."""


@dataclass(frozen=True)
class Recipe:
    """Everything that decides the trained weights; a resumed run must use the same."""

    data: tuple[str, ...]
    kind: str
    training: str
    layers: int
    units: int
    window: int
    batch: int
    epochs: int
    lr: float
    lr_end: float
    patience: int
    clip: float
    seed: int
    ar_reset_steps: int
    batches_per_epoch: int | None
    init_from: str | None = None  # a checkpoint whose best weights start this run
    where: tuple[str, ...] = ()  # keep only trials whose condition has these key=value pairs
    prime_steps: int = 0  # the first input fed this many times before the first step (CONTRACT.md)
    t0_windows: int = 0  # windows per mini-batch that start at a trial's t = 0
    window_starts: str = "any"  # "letters": windows start where a letter starts (writing)
    window_history: str = "prime"  # "trial": a window starts from its trial's state before it
    stroke_start_weight: float = 1.0  # the loss weight of the steps around a stroke's start after a lift
    stroke_end_weight: float = 1.0  # the loss weight of the steps around a stroke's end in a lift
    first_steps_weight: float = 1.0  # the loss weight of a trial's first `first_steps` steps
    first_steps: int = FIRST_STEPS  # how many steps from t = 0 --first-steps-weight weighs
    input_noise: float = 0.0  # std of the Gaussian noise added to the window's inputs (normalised units)
    dropout: float = 0.0  # dropout between the LSTM layers while training (none at run time)
    master_torque_smoothing_s: float = 0.0  # the recorded master torques smoothed by a Gaussian of this σ, s
    ar_feedback: str = "all"  # autoregressive: what the rollout feeds back (AR_FEEDBACKS)
    ar_tf_weight: float = 0.0  # autoregressive: the teacher-forcing loss of the same windows, added at this weight
    loss: str = "mse"  # the training loss on the normalised outputs (LOSSES); validation stays the MSE
    height_shift_m: float = 0.0  # each window moved up or down by up to this, m (kinematics.shift_height)
    height_shift_t0: str = "shift"  # whether the t0 windows are shifted too (HEIGHT_SHIFT_T0)
    select_every: int | None = None  # closed-loop selection every N epochs …
    select_split: str | None = None  # … on this named split (selection.SPLITS)

    def check(self) -> None:
        if self.kind not in contract.KINDS:
            raise ConfigError(f"--kind {self.kind!r}: expected one of {list(contract.KINDS)}")
        if self.training not in contract.TRAININGS:
            raise ConfigError(f"--training {self.training!r}: expected one of {list(contract.TRAININGS)}")
        if self.kind == "s2m" and self.training == "autoregressive":
            raise ConfigError(
                "--kind s2m cannot be trained --training autoregressive: its input (slave) is not "
                "its output (master), so there is no prediction to feed back as the next input"
            )
        positive = {
            "--layers": self.layers,
            "--units": self.units,
            "--window": self.window,
            "--batch": self.batch,
            "--epochs": self.epochs,
            "--ar-reset-steps": self.ar_reset_steps,
            "--patience": self.patience,
        }
        for option, value in positive.items():
            if value < 1:
                raise ConfigError(f"{option} must be at least 1, got {value}")
        if self.batches_per_epoch is not None and self.batches_per_epoch < 1:
            raise ConfigError(f"--batches-per-epoch must be at least 1, got {self.batches_per_epoch}")
        if not (self.lr > 0 and 0 < self.lr_end <= self.lr):
            raise ConfigError(f"need 0 < --lr-end <= --lr, got --lr {self.lr} --lr-end {self.lr_end}")
        if self.clip <= 0:
            raise ConfigError(f"--clip must be positive, got {self.clip}")
        if not 0 <= self.prime_steps <= contract.MAX_PRIME_STEPS:
            raise ConfigError(f"--prime-steps must be 0 … {contract.MAX_PRIME_STEPS}, got {self.prime_steps}")
        if not 0 <= self.t0_windows <= self.batch:
            raise ConfigError(f"--t0-windows must be 0 … --batch ({self.batch}), got {self.t0_windows}")
        if self.window_starts not in WINDOW_STARTS:
            raise ConfigError(f"--window-starts {self.window_starts!r}: expected one of {list(WINDOW_STARTS)}")
        if self.window_history not in WINDOW_HISTORIES:
            raise ConfigError(f"--window-history {self.window_history!r}: expected one of {list(WINDOW_HISTORIES)}")
        for option, weight in (("--stroke-start-weight", self.stroke_start_weight),
                               ("--stroke-end-weight", self.stroke_end_weight),
                               ("--first-steps-weight", self.first_steps_weight)):
            if not (math.isfinite(weight) and weight > 0):
                raise ConfigError(f"{option} must be positive, got {weight}")
        if self.first_steps < 1:
            raise ConfigError(f"--first-steps must be at least 1, got {self.first_steps}")
        if not (math.isfinite(self.input_noise) and self.input_noise >= 0):
            raise ConfigError(f"--input-noise must be 0 or more, got {self.input_noise}")
        if not (math.isfinite(self.dropout) and 0 <= self.dropout < 1):
            raise ConfigError(f"--dropout must be 0 or more and below 1, got {self.dropout}")
        if not (math.isfinite(self.master_torque_smoothing_s) and 0 <= self.master_torque_smoothing_s <= 0.1):
            raise ConfigError(f"--master-torque-smoothing-s must be 0 … 0.1 s, got {self.master_torque_smoothing_s}")
        if self.dropout and self.layers < 2:
            raise ConfigError(f"--dropout acts between LSTM layers; --layers {self.layers} has none")
        if not (math.isfinite(self.height_shift_m) and 0 <= self.height_shift_m <= MAX_HEIGHT_SHIFT_M):
            raise ConfigError(f"--height-shift-m must be 0 … {MAX_HEIGHT_SHIFT_M}, got {self.height_shift_m}")
        if self.height_shift_t0 not in HEIGHT_SHIFT_T0:
            raise ConfigError(f"--height-shift-t0 must be one of {', '.join(HEIGHT_SHIFT_T0)}, got {self.height_shift_t0!r}")
        if not (math.isfinite(self.ar_tf_weight) and self.ar_tf_weight >= 0):
            raise ConfigError(f"--ar-tf-weight must be 0 or more, got {self.ar_tf_weight}")
        if self.ar_tf_weight and self.training != "autoregressive":
            raise ConfigError("--ar-tf-weight is for --training autoregressive: teacher forcing has only that loss")
        if self.loss not in LOSSES:
            raise ConfigError(f"--loss {self.loss!r}: expected one of {list(LOSSES)}")
        if self.ar_feedback not in AR_FEEDBACKS:
            raise ConfigError(f"--ar-feedback {self.ar_feedback!r}: expected one of {list(AR_FEEDBACKS)}")
        if self.ar_feedback == "master" and (self.kind != "sm2sm" or self.training != "autoregressive"):
            raise ConfigError(
                f"--ar-feedback master is for --kind sm2sm --training autoregressive (got --kind "
                f"{self.kind} --training {self.training}): only sm2sm has a master half to feed back"
            )
        if (self.select_every is None) != (self.select_split is None):
            raise ConfigError("--select-every and --select-split go together (every N epochs, on which split)")
        if self.select_every is not None and self.select_every < 1:
            raise ConfigError(f"--select-every must be at least 1, got {self.select_every}")


def recipe_defaults() -> dict[str, Any]:
    """Each option's default: a checkpoint or record written before an option existed lacks
    its key, and it trained as that option's default does."""
    return {f.name: f.default for f in fields(Recipe) if f.default is not MISSING}


def _columns(layout: Sequence[str]) -> list[int]:
    return [contract.VALUES.index(name) for name in layout]


def initial_virtual_master(slave: np.ndarray) -> np.ndarray:
    """The virtual master at the first step (CONTRACT.md): the slave's θ, θ̇ with τ = −τs."""
    return np.concatenate((slave[..., :6], -slave[..., 6:9]), axis=-1)


def first_input(values: np.ndarray, kind: str) -> np.ndarray:
    """The 18 values of a trial's first runtime input from its first record(s) [..., 18]: for
    sm2sm the master half is the initial virtual master (the runtime has no prediction yet)."""
    first = np.array(values, dtype=np.float64, copy=True)
    if kind == "sm2sm":
        first[..., N_SLAVE:] = initial_virtual_master(first[..., :N_SLAVE])
    return first


class WindowSampler:
    """Random windows of `window` steps (window + 1 samples: inputs and their next-step
    targets) from the 20 ms sequences of the training trials, every phase offset.

    With `prime_steps` P > 0 each sequence is the primed one the runtime sees: P copies of its
    first runtime input, then the recording; a window is drawn as before and comes with the P
    samples before it (P + window + 1 samples): for a window at t = 0 those are the priming
    copies, later ones get P steps of real context. The loss skips those P steps.

    `t0_windows` of each batch start at t = 0 (of a random phase offset of the training trials
    in turn); `window_starts="letters"` draws the starts among the letter starts only.

    `stroke_start_weight` W ≠ 1 weighs the targets of the steps around every stroke's start
    after a pen lift (STROKE_START_STEPS) W times in the loss (`target_weights`), and
    `stroke_end_weight` those around every stroke's end in a lift (STROKE_END_STEPS), and
    `first_steps_weight` a trial's first `first_steps` steps."""

    def __init__(self, trials: Sequence[Trial], normaliser: Normaliser, window: int, prime_steps: int = 0,
                 kind: str = "s2s", t0_windows: int = 0, window_starts: str = "any",
                 stroke_start_weight: float = 1.0, stroke_end_weight: float = 1.0,
                 first_steps_weight: float = 1.0, first_steps: int = FIRST_STEPS,
                 height_shift_m: float = 0.0, height_shift_t0: str = "shift") -> None:
        raw = [s for t in trials for s in downsample(t.values)]
        self.trials = len(trials)
        self.prime = prime_steps
        self.t0_windows = t0_windows
        self.lengths = np.array([len(s) for s in raw])
        shortest = int(self.lengths.min()) - 1
        self.window = min(window, shortest)
        self.data = np.zeros((len(raw), prime_steps + int(self.lengths.max()), len(contract.VALUES)), np.float32)
        # With a height shift the windows are moved in SI units when drawn, then normalised.
        self.height_shift_m = height_shift_m
        self.shift_t0 = height_shift_t0 == "shift"
        self.normaliser = normaliser
        self.si = np.zeros(self.data.shape) if height_shift_m else None
        for row, sequence in enumerate(raw):
            primed = np.concatenate((np.repeat(first_input(sequence[:1], kind), prime_steps, axis=0), sequence))
            self.data[row, : len(primed)] = normaliser.normalise(primed)
            if self.si is not None:
                self.si[row, : len(primed)] = primed
        self.steps = int((self.lengths - 1).sum())
        self.starts: np.ndarray | None = None  # [n, 2]: (sequence, start step) pairs to draw from
        if window_starts == "letters":
            self.starts = self._letter_starts(trials)
        self.weights: np.ndarray | None = None  # [sequence, primed step]: each target's loss weight
        if stroke_start_weight != 1.0 or stroke_end_weight != 1.0 or first_steps_weight != 1.0:
            self.weights = self._loss_weights(trials, stroke_start_weight, stroke_end_weight, first_steps_weight,
                                              first_steps, prime_steps)

    def _loss_weights(self, trials: Sequence[Trial], start_weight: float, end_weight: float,
                      first_weight: float, first_steps: int, prime_steps: int) -> np.ndarray:
        weights = np.ones(self.data.shape[:2], np.float32)
        weighed = np.zeros(weights.shape, bool)  # where two spans overlap the larger weight holds
        for option, weight, find, (before, after), missing in (
                ("--stroke-start-weight", start_weight, stroke_start_records, STROKE_START_STEPS,
                 "no stroke starts after a pen lift"),
                ("--stroke-end-weight", end_weight, stroke_end_records, STROKE_END_STEPS,
                 "no stroke ends in a pen lift"),
                # Record 0's step is an input only; its span reaches the targets of steps 1 … first_steps.
                ("--first-steps-weight", first_weight, lambda _: [0], (0, first_steps + 1), None)):
            if weight == 1.0:
                continue
            found = 0
            for t_index, trial in enumerate(trials):
                records = find(trial.source)
                found += len(records)
                for offset in range(contract.RECORDS_PER_STEP):
                    row = t_index * contract.RECORDS_PER_STEP + offset
                    for record in records:
                        step = prime_steps + _first_step_at(record, offset)
                        span = slice(max(step - before, 0), step + after)
                        weights[row, span] = np.where(weighed[row, span], np.maximum(weights[row, span], weight),
                                                      weight)
                        weighed[row, span] = True
            if not found:
                raise DatasetError(f"{option}: {missing} in the training trials")
        return weights

    def target_weights(self, which: np.ndarray, starts: np.ndarray) -> torch.Tensor | None:
        """The loss weight of every target of the windows at (`which`, `starts`) [window, batch],
        None when every step weighs alike."""
        if self.weights is None:
            return None
        steps = starts[:, None] + self.prime + 1 + np.arange(self.window)
        return torch.from_numpy(self.weights[which[:, None], steps].T.copy())

    def _letter_starts(self, trials: Sequence[Trial]) -> np.ndarray:
        pairs = []
        for t_index, trial in enumerate(trials):
            records = letter_start_records(trial.source)
            for offset in range(contract.RECORDS_PER_STEP):
                row = t_index * contract.RECORDS_PER_STEP + offset
                latest = self.lengths[row] - 1 - self.window  # the window must fit in the sequence
                for record in records:
                    step = _first_step_at(record, offset)
                    if 0 <= step <= latest:
                        pairs.append((row, step))
        if not pairs:
            raise DatasetError(f"--window-starts letters: no letter starts early enough for a {self.window}-step window")
        return np.array(sorted(set(pairs)))

    def draw(self, rng: np.random.Generator, batch: int) -> torch.Tensor:
        """[prime_steps + window + 1, batch, 18]"""
        return self.draw_weighted(rng, batch)[0]

    def draw_weighted(self, rng: np.random.Generator, batch: int) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The windows `draw` gives and their targets' loss weights (`target_weights`)."""
        which, starts = self._pick(rng, batch)
        shift = self._shifts(rng, batch)
        return self._window(which, starts, shift), self.target_weights(which, starts)

    def draw_with_history(self, rng: np.random.Generator, batch: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The windows `draw` gives for the same generator state, with each one's history: the
        primed sequence before the window's first input (prime_steps + start steps), zero-padded
        to the longest, [longest, batch, 18], and its lengths [batch]."""
        return self.draw_weighted_with_history(rng, batch)[:3]

    def draw_weighted_with_history(self, rng: np.random.Generator, batch: int) -> tuple[
            torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """`draw_with_history` and the targets' loss weights (`target_weights`)."""
        which, starts = self._pick(rng, batch)
        shift = self._shifts(rng, batch)
        lengths = self.prime + starts
        longest = int(lengths.max())
        history = self._rows(which, np.broadcast_to(np.arange(longest), (len(which), longest)), shift)
        history[np.arange(longest)[:, None] >= lengths[None, :]] = 0.0
        return (self._window(which, starts, shift), torch.from_numpy(history), torch.from_numpy(lengths),
                self.target_weights(which, starts))

    def _shifts(self, rng: np.random.Generator, batch: int) -> np.ndarray | None:
        """Each window's height shift, m (uniform in ±height_shift_m), None without; drawn only
        with a shift, so runs without one draw the very windows they drew before it existed."""
        if not self.height_shift_m:
            return None
        shift = rng.uniform(-self.height_shift_m, self.height_shift_m, size=batch)
        if not self.shift_t0:
            shift[: self.t0_windows] = 0.0  # _pick puts the t0 windows first
        return shift

    def _rows(self, which: np.ndarray, steps: np.ndarray, shift: np.ndarray | None) -> np.ndarray:
        """The normalised values at (`which`[b], `steps`[b, k]) as [k, b, 18], each row moved by
        its `shift` (kinematics.shift_height)."""
        if shift is None or self.si is None:
            return self.data[which[:, None], steps].transpose(1, 0, 2).copy()
        moved = shift_height(self.si[which[:, None], steps], shift[:, None])
        return self.normaliser.normalise(moved).transpose(1, 0, 2).copy()

    def _window(self, which: np.ndarray, starts: np.ndarray, shift: np.ndarray | None = None) -> torch.Tensor:
        steps = starts[:, None] + np.arange(self.prime + self.window + 1)
        return torch.from_numpy(self._rows(which, steps, shift))

    def _pick(self, rng: np.random.Generator, batch: int) -> tuple[np.ndarray, np.ndarray]:
        """(sequence, start step) of each window of a mini-batch."""
        if self.starts is not None:
            picked = self.starts[rng.integers(0, len(self.starts), size=batch)]
            which, starts = picked[:, 0], picked[:, 1]
        else:
            which = rng.integers(0, len(self.data), size=batch)
            starts = rng.integers(0, self.lengths[which] - self.window)
        if self.t0_windows:
            # Every training trial's start in turn (a random phase offset of it), so the first
            # steps are trained in every epoch however few windows land there by chance.
            n = self.t0_windows
            order = np.concatenate([rng.permutation(self.trials) for _ in range(-(-n // self.trials))])[:n]
            which[:n] = order * contract.RECORDS_PER_STEP + rng.integers(0, contract.RECORDS_PER_STEP, size=n)
            starts[:n] = 0
        return which, starts


def _first_step_at(record: int, offset: int) -> int:
    """The first 20 ms step of phase offset `offset` at or after 1 ms record `record`."""
    return -(-(record - offset) // contract.RECORDS_PER_STEP)


def weighted_loss(predicted: torch.Tensor, targets: torch.Tensor, weights: torch.Tensor | None,
                  loss: str = "mse") -> torch.Tensor:
    """The mean squared error (loss "mse") or the mean absolute error ("l1") over [steps, batch,
    n], each step's error times its weight [steps, batch] and divided by the weights' sum (so
    the loss keeps its scale); the plain mean for None."""
    error = predicted - targets
    per_value = error.pow(2) if loss == "mse" else error.abs()
    if weights is None:
        return per_value.mean()
    return (per_value.mean(dim=-1) * weights).sum() / weights.sum()


def history_state(policy: Policy, history: torch.Tensor, lengths: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor] | None:
    """The LSTM state after each row's `lengths` steps of `history` [longest, batch, n_in]
    (zeros where a row has none), teacher-forced and without gradient: the state a closed-loop
    run is in when it reaches the window."""
    if int(lengths.max()) == 0:
        return None
    with torch.no_grad():
        packed = torch.nn.utils.rnn.pack_padded_sequence(history, lengths.clamp(min=1), enforce_sorted=False)
        _, (h, c) = policy.lstm(packed)
        none = lengths == 0
        h[:, none], c[:, none] = 0.0, 0.0
    return h, c


def validation_sequences(trials: Sequence[Trial], normaliser: Normaliser, kind: str) -> torch.Tensor:
    """Every phase offset of the validation trials, cut to a common length: [steps + 1, n, 18].
    For sm2sm the master values of the first sample are the initial virtual master."""
    raw = [s for t in trials for s in downsample(t.values)]
    length = min(len(s) for s in raw)
    stacked = np.stack([s[:length] for s in raw], axis=1)
    if kind == "sm2sm":
        stacked = stacked.copy()
        stacked[0, :, N_SLAVE:] = initial_virtual_master(stacked[0, :, :N_SLAVE])
    return torch.from_numpy(normaliser.normalise(stacked))


def primed_state(policy: Policy, first: torch.Tensor, prime_steps: int) -> tuple[torch.Tensor, torch.Tensor] | None:
    """The LSTM state after the priming: `first` [batch, n_in] fed `prime_steps` times from
    zeros (None for no priming: zeros)."""
    if prime_steps == 0:
        return None
    _, state = policy.lstm(first[None].expand(prime_steps, *first.shape).contiguous())
    return state


def runtime_rollout(policy: Policy, kind: str, inputs: torch.Tensor, prime_steps: int = 0) -> torch.Tensor:
    """The policy as the runtime uses it, on recorded inputs [steps, n, n_in]. The measured
    slave comes in every step (the recorded one here); sm2sm gets its own predicted master back
    as the virtual master. s2s commands the very values it takes in: the slave tracks the
    prediction and the next measured state is mostly the model's own output, corrected where
    the ruler and paper stop it. Offline, with no ruler, that is a rollout with the prediction
    fed back and the recorded state put back every VALIDATION_RESET_STEPS steps. (Measured on
    the drawing demonstrations: the recorded slave in every step ranked the teacher-forcing
    epochs best for the autoregressive fine-tuning; a never-reset rollout stayed at or above
    the loss of predicting the mean trajectory for every model: no signal.) With priming the
    first input is fed `prime_steps` times first, as the runtime does."""
    state = primed_state(policy, inputs[0], prime_steps)
    if kind == "sm2sm":
        return rollout(policy, inputs, N_SLAVE, reset_steps=None, state=state)
    if kind == "s2s":
        return rollout(policy, inputs, 0, reset_steps=VALIDATION_RESET_STEPS, state=state)
    return policy(inputs, state)


def _rng_states(rng: np.random.Generator) -> dict[str, Any]:
    return {"torch": torch.get_rng_state(), "numpy": rng.bit_generator.state, "random": random.getstate()}


def _restore_rng_states(states: dict[str, Any], rng: np.random.Generator) -> None:
    torch.set_rng_state(states["torch"])
    rng.bit_generator.state = states["numpy"]
    random.setstate(states["random"])


def _save_atomically(checkpoint: dict[str, Any], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    torch.save(checkpoint, partial)
    os.replace(partial, path)


def load_checkpoint(path: Path) -> dict[str, Any]:
    try:
        # Our own file: it holds NumPy and Python RNG states besides tensors.
        return torch.load(path, weights_only=False)
    except Exception as error:  # torch raises assorted types for truncated or foreign files
        raise ConfigError(f"{path}: not a readable checkpoint ({error})") from error


def _learning_rate(recipe: Recipe, epoch: int) -> float:
    """Cosine from --lr at epoch 0 to --lr-end at the last epoch."""
    progress = epoch / max(recipe.epochs - 1, 1)
    return recipe.lr_end + 0.5 * (recipe.lr - recipe.lr_end) * (1 + math.cos(math.pi * progress))


def _fresh_checkpoint(recipe: Recipe, dataset: Dataset, normaliser: Normaliser, policy: Policy,
                      sampler: WindowSampler, validation: torch.Tensor, split: Split | None) -> dict[str, Any]:
    in_columns = _columns(contract.input_layout(recipe.kind))
    verify = validation[: min(VERIFY_STEPS, validation.shape[0] - 1), 0, in_columns]
    if verify.shape[0] < 50:
        raise ConfigError(
            f"validation trials give only {verify.shape[0]} steps; the export check needs 50 (1 s of data)"
        )
    return {
        "recipe": asdict(recipe),
        "task": dataset.task,
        "dataset": dataset.describe(),
        "fingerprint": dataset.fingerprint(),
        "train_trials": [t.name for t in dataset.train],
        "validation_trials": [t.name for t in dataset.validation],
        "normaliser": {"min": normaliser.minimum.tolist(), "max": normaliser.maximum.tolist()},
        "window": sampler.window,
        "batches_per_epoch": recipe.batches_per_epoch or math.ceil(sampler.steps / (recipe.batch * sampler.window)),
        "verify_inputs": verify.clone(),
        "epoch": 0,
        "history": [],
        "best": {"epoch": 0, "val_loss": math.inf, "state": None},
        "finished": None,
        "wall_time_s": 0.0,
        "command_lines": [],
        "init_from": None,
        # Closed-loop selection: the split, every scored snapshot, and the pick (with its weights).
        "selection": {"split": split.describe(), "snapshots": [], "pick": None} if split is not None else None,
    }


def _check_resumable(checkpoint: dict[str, Any], recipe: Recipe, dataset: Dataset, path: Path) -> None:
    stored = checkpoint["recipe"]
    defaults = recipe_defaults()
    differences = [  # the data folders are compared by content (the fingerprint), not by path
        f"{name} {stored.get(name, defaults.get(name))!r} in the checkpoint, {value!r} now"
        for name, value in asdict(recipe).items()
        if name != "data" and stored.get(name, defaults.get(name)) != value
    ]
    if differences:
        raise ConfigError(f"{path}: --resume with different options: " + "; ".join(differences))
    if checkpoint["fingerprint"] != dataset.fingerprint():
        raise ConfigError(f"{path}: --resume with different data than the checkpoint was trained on")


def _start_from(path: Path, recipe: Recipe, dataset: Dataset, policy: Policy) -> str:
    """Loads the best weights of another run on the same data into `policy` (a warm start, e.g.
    autoregressive training from a teacher-forcing model); returns what it started from."""
    source = load_checkpoint(path)
    theirs = source["recipe"]
    differences = [f"--{name} {theirs[name]} there, {getattr(recipe, name)} here"
                   for name in ("kind", "layers", "units") if theirs[name] != getattr(recipe, name)]
    if differences:
        raise ConfigError(f"--init-from {path}: another model: " + "; ".join(differences))
    if source["fingerprint"] != dataset.fingerprint():
        raise ConfigError(f"--init-from {path}: trained on other data (or another split), so other ranges")
    if source["best"]["state"] is None:
        raise ConfigError(f"--init-from {path}: no epoch finished yet")
    start = shipped(source)  # the closed-loop pick where that run selected in closed loop
    policy.load_state_dict(start["state"])
    how = (f"closed-loop pick epoch {start['epoch']} ({start['successes']}/{start['trials']} on "
           f"{source['selection']['split']['name']})" if "successes" in start else f"best epoch {start['epoch']}")
    return (f"{path.name}: {theirs['training']}, {how} of "
            f"{len(source['history'])}, validation {start['val_loss']:.3g}")


def _score_snapshot(checkpoint: dict[str, Any], policy: Policy, epoch: int, val_loss: float,
                    scorer: Scorer, split: Split) -> dict[str, Any]:
    """Exports the current weights to a temporary file and scores them in closed loop on the
    split; records the score in checkpoint["selection"] and makes the snapshot the pick if it is
    better. A snapshot whose export check fails, or that the system could not score
    (ScoringUnavailable), is logged and skipped, never the run's end."""
    selection = checkpoint["selection"]
    state = {k: v.detach().clone() for k, v in policy.state_dict().items()}
    snapshot: dict[str, Any] = {"epoch": epoch, "val_loss": val_loss}
    with tempfile.TemporaryDirectory(prefix="bilateral-snapshot-") as work:
        path = Path(work) / f"epoch-{epoch:04d}.onnx"
        try:
            snapshot["export_max_abs_diff"] = export_snapshot(checkpoint, snapshot | {"state": state}, path)
        except ExportError as error:
            tqdm.write(f"warning: epoch {epoch}: snapshot skipped, its export check failed: {error}")
            snapshot["skipped"] = str(error)
            selection["snapshots"].append(snapshot)
            return snapshot
        try:
            score = scorer(path, split)
        except ScoringUnavailable as error:
            tqdm.write(f"warning: epoch {epoch}: snapshot left unscored, training goes on: {error}")
            snapshot["skipped"] = f"not scored: {error}"
            selection["snapshots"].append(snapshot)
            return snapshot
    snapshot |= {k: score[k] for k in ("successes", "trials", "secondary", "per_condition", "refused", "lost", "attempts") if k in score}
    snapshot["seconds"] = float(score.get("seconds", 0.0))
    selection["snapshots"].append(snapshot)
    if better(snapshot, selection["pick"]):
        selection["pick"] = snapshot | {"state": state}
    pick = selection["pick"]
    tqdm.write(f"epoch {epoch}: closed loop {snapshot['successes']}/{snapshot['trials']} on {split.name} "
          f"(secondary {snapshot['secondary']:.3f}, {snapshot['seconds']:.1f} s); pick epoch {pick['epoch']} "
          f"({pick['successes']}/{pick['trials']})")
    return snapshot


def train(recipe: Recipe, out: Path, checkpoint_path: Path, resume: bool, command_line: str,
          stop_after: int | None = None, scorer: Scorer | None = None, select_binary: Path | None = None,
          select_jobs: int = 2, adopt_from: Path | None = None, pause_at: int | None = None,
          end_at: int | None = None) -> dict[str, Any] | None:
    """Trains (or resumes) and exports; returns the training record, or None when stopped by
    `stop_after` (epochs in this call) or `pause_at` (the run's epoch: a seed race's round,
    race.py) before the end; the checkpoint then holds everything to resume. With
    recipe.select_every, `scorer` (default: selection.BilateralScorer, the real system, with
    `select_binary` and `select_jobs`) scores the snapshots in closed loop and the run ships the
    best of them. With `adopt_from` (a folder) and no checkpoint yet, a finished run there of
    this very recipe and data is taken over instead (adopt.py) and resumed as this run's own.
    With `end_at` the run finishes once it has trained that many epochs, the schedule still that
    of recipe.epochs, and ships its pick so far: the run paused there (`pause_at`) and finished,
    weight for weight (a shorter schedule would be another run)."""
    recipe.check()
    if pause_at is not None and pause_at < 1:
        raise ConfigError(f"--pause-at must be an epoch of at least 1, got {pause_at}")
    if end_at is not None:
        if end_at < 1:
            raise ConfigError(f"--end-at must be an epoch of at least 1, got {end_at}")
        # Otherwise the epoch it ends at would be scored when trained through but not when
        # resumed from a pause there, and the two would ship differently.
        if recipe.select_split is not None and end_at % recipe.select_every:
            raise ConfigError(f"--end-at {end_at}: not a multiple of --select-every {recipe.select_every}, "
                              f"so its last snapshot would not be scored")
    run_started = time.perf_counter()
    dataset = smooth_master_torque(load_dataset([Path(d) for d in recipe.data], recipe.where),
                                   recipe.master_torque_smoothing_s)
    split = None
    if recipe.select_split is not None:
        try:
            split = get_split(recipe.select_split, dataset.task, recipe.where)
        except SelectionError as error:
            raise ConfigError(str(error)) from error
        if scorer is None:
            try:
                scorer = BilateralScorer(select_binary or DEFAULT_BINARY, jobs=select_jobs)
            except SelectionError as error:
                raise ConfigError(str(error)) from error
    normaliser = Normaliser.fit(dataset.train)
    in_columns = _columns(contract.input_layout(recipe.kind))
    out_columns = _columns(contract.output_layout(recipe.kind))

    torch.manual_seed(recipe.seed)
    np_rng = np.random.default_rng(recipe.seed)
    random.seed(recipe.seed)
    policy = Policy(len(in_columns), len(out_columns), recipe.layers, recipe.units, recipe.dropout)
    optimiser = torch.optim.Adam(policy.parameters(), lr=recipe.lr)
    sampler = WindowSampler(dataset.train, normaliser, recipe.window, recipe.prime_steps, recipe.kind,
                            recipe.t0_windows, recipe.window_starts, recipe.stroke_start_weight,
                            recipe.stroke_end_weight, recipe.first_steps_weight, recipe.first_steps,
                            recipe.height_shift_m, recipe.height_shift_t0)
    validation = validation_sequences(dataset.validation, normaliser, recipe.kind)
    prime = recipe.prime_steps
    val_inputs, val_targets = validation[:-1][..., in_columns], validation[1:][..., out_columns]

    if adopt_from is not None and not checkpoint_path.is_file():
        try:
            source = adopt(recipe, dataset, adopt_from, checkpoint_path, end_at)
        except AdoptError as error:
            raise ConfigError(str(error)) from error
        if source is not None:
            print(f"adopted {source}: a finished run of this recipe on this data, not trained again")
            resume = True
    if resume and checkpoint_path.is_file():
        checkpoint = load_checkpoint(checkpoint_path)
        _check_resumable(checkpoint, recipe, dataset, checkpoint_path)
        policy.load_state_dict(checkpoint["model"])
        optimiser.load_state_dict(checkpoint["optimiser"])
        _restore_rng_states(checkpoint["rng"], np_rng)
        checkpoint.setdefault("selection", None)  # written before closed-loop selection existed
        if split is not None and checkpoint["selection"]["split"] != split.describe():
            raise ConfigError(f"{checkpoint_path}: --resume with another selection split than "
                              f"{checkpoint['selection']['split']['name']} as the checkpoint defines it")
        print(f"resuming {checkpoint_path} after epoch {checkpoint['epoch']}")
    else:
        checkpoint = _fresh_checkpoint(recipe, dataset, normaliser, policy, sampler, validation, split)
        if recipe.init_from is not None:
            checkpoint["init_from"] = _start_from(Path(recipe.init_from), recipe, dataset, policy)
    if checkpoint["finished"] is not None and checkpoint.get("end_at") != end_at:
        # A finished run ships as it ended; asked for another end it would pass for that run.
        raise ConfigError(f"{checkpoint_path}: {checkpoint['finished']}, not "
                          + (f"--end-at {end_at}" if end_at is not None else "the whole schedule")
                          + "; move it away to train that run")
    if end_at is not None and checkpoint["epoch"] > end_at:
        raise ConfigError(f"{checkpoint_path}: already trained {checkpoint['epoch']} epochs, past --end-at {end_at}; "
                          f"its snapshots after epoch {end_at} cannot be taken back")
    checkpoint["command_lines"].append(command_line)
    wall_before = checkpoint["wall_time_s"]
    if sampler.window < recipe.window and checkpoint["epoch"] == 0:
        print(f"note: --window {recipe.window} is longer than the shortest 20 ms sequence; using {sampler.window} steps")

    if checkpoint["finished"] is None:
        checkpoint["end_at"] = end_at  # the end of the call that finishes it is the run's
    epochs_this_run = 0
    bar = tqdm(total=recipe.epochs, initial=checkpoint["epoch"], desc=out.name, unit="epoch", dynamic_ncols=True)
    while checkpoint["finished"] is None:
        if end_at is not None and checkpoint["epoch"] >= end_at:
            checkpoint["finished"] = _ended(checkpoint["epoch"], recipe.epochs, end_at)
            break
        if stop_after is not None and epochs_this_run == stop_after:
            bar.close()
            print(f"stopped after {stop_after} epoch(s) as asked; continue with --resume")
            return None
        if pause_at is not None and checkpoint["epoch"] >= pause_at:
            bar.close()
            print(f"paused at epoch {checkpoint['epoch']} of {recipe.epochs} as asked (--pause-at {pause_at}); "
                  f"continue with --resume")
            return None
        epoch = checkpoint["epoch"]
        for group in optimiser.param_groups:
            group["lr"] = _learning_rate(recipe, epoch)
        started = time.perf_counter()
        policy.train()
        losses = []
        for _ in range(checkpoint["batches_per_epoch"]):
            if recipe.window_history == "trial":
                window, history, lengths, weights = sampler.draw_weighted_with_history(np_rng, recipe.batch)
                state = history_state(policy, history[..., in_columns], lengths)
                window, first = window[prime:], 0  # the trial before it replaces its P steps
            else:
                (window, weights), state, first = sampler.draw_weighted(np_rng, recipe.batch), None, prime
            inputs, targets = window[:-1][..., in_columns], window[first + 1:][..., out_columns]
            if recipe.input_noise:
                # The model then learns to steer back from states a little off the demonstrations,
                # the states its own errors put it in in closed loop; the targets stay clean.
                inputs = inputs + recipe.input_noise * torch.randn_like(inputs)
            if recipe.training == "autoregressive":
                # The priming (or the steps before a later window) teacher-forced, no loss on it.
                if first:
                    state = policy.lstm(inputs[:first])[1]
                fed_back_from = N_SLAVE if recipe.ar_feedback == "master" else 0
                predicted = rollout(policy, inputs[first:], fed_back_from, recipe.ar_reset_steps, state=state)
            else:
                predicted = policy(inputs, state)[first:]
            loss = weighted_loss(predicted, targets, weights, recipe.loss)
            if recipe.ar_tf_weight:
                # The free runs' loss alone shortened the strokes of a teacher-forcing start
                # (onnx/retrain, fifteenth sitting); the same windows teacher-forced hold the fit.
                loss = loss + recipe.ar_tf_weight * weighted_loss(policy(inputs[first:], state), targets, weights,
                                                                  recipe.loss)
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), recipe.clip)
            optimiser.step()
            losses.append(loss.item())
        trained = time.perf_counter()
        policy.eval()
        with torch.no_grad():
            val_loss = torch.nn.functional.mse_loss(
                runtime_rollout(policy, recipe.kind, val_inputs, prime), val_targets).item()
        finished = time.perf_counter()

        checkpoint["epoch"] = epoch + 1
        checkpoint["history"].append({
            "epoch": epoch + 1,
            "train_loss": float(np.mean(losses)),
            "val_loss": val_loss,
            "lr": optimiser.param_groups[0]["lr"],
            "train_s": trained - started,
            "val_s": finished - trained,
        })
        best = checkpoint["best"]
        if val_loss < best["val_loss"]:
            best.update(epoch=epoch + 1, val_loss=val_loss,
                        state={k: v.detach().clone() for k, v in policy.state_dict().items()})
        if not math.isfinite(val_loss) or not math.isfinite(checkpoint["history"][-1]["train_loss"]):
            checkpoint["finished"] = f"diverged at epoch {epoch + 1} (loss not finite)"
        elif epoch + 1 == recipe.epochs:
            checkpoint["finished"] = f"all {recipe.epochs} epochs"
        elif epoch + 1 - best["epoch"] >= recipe.patience:
            checkpoint["finished"] = f"early stop at epoch {epoch + 1}: no better validation for {recipe.patience} epochs"
        elif end_at is not None and epoch + 1 >= end_at:
            checkpoint["finished"] = _ended(epoch + 1, recipe.epochs, end_at)
        if split is not None and scorer is not None and math.isfinite(val_loss) and (
                (epoch + 1) % recipe.select_every == 0 or checkpoint["finished"] is not None):
            selected = time.perf_counter()
            _score_snapshot(checkpoint, policy, epoch + 1, val_loss, scorer, split)
            checkpoint["history"][-1]["select_s"] = time.perf_counter() - selected
        checkpoint["model"] = policy.state_dict()
        checkpoint["optimiser"] = optimiser.state_dict()
        checkpoint["rng"] = _rng_states(np_rng)
        checkpoint["wall_time_s"] = wall_before + time.perf_counter() - run_started
        _save_atomically(checkpoint, checkpoint_path)
        epochs_this_run += 1
        bar.update(1)
        bar.set_postfix(loss=f"{checkpoint['history'][-1]['train_loss']:.2e}", val=f"{val_loss:.2e}",
                        best=f"{best['val_loss']:.2e}@{best['epoch']}")
    bar.close()
    if checkpoint["best"]["state"] is None:
        raise ConfigError(f"{checkpoint_path}: training {checkpoint['finished']} before any finite validation loss")
    print(f"{out.name}: {checkpoint['finished']}; best validation {checkpoint['best']['val_loss']:.3e} "
          f"at epoch {checkpoint['best']['epoch']}")
    if (checkpoint.get("selection") or {}).get("pick") is not None:
        pick = checkpoint["selection"]["pick"]
        print(f"{out.name}: ships the closed-loop pick, epoch {pick['epoch']}: {pick['successes']}/{pick['trials']} "
              f"on {checkpoint['selection']['split']['name']} (validation {pick['val_loss']:.3e})")

    max_abs_diff = export_checkpoint(checkpoint, out)
    checkpoint["wall_time_s"] = wall_before + time.perf_counter() - run_started
    _save_atomically(checkpoint, checkpoint_path)
    with torch.no_grad():  # the first validation sequence, for the plot
        shown = runtime_rollout(policy_from_checkpoint(checkpoint), recipe.kind, val_inputs[:, :1], prime)[:, 0]
    plot_training(checkpoint, shown.numpy(), val_targets[:, 0].numpy(), normaliser, out.with_suffix(".loss.png"))
    record = training_record(checkpoint, out, max_abs_diff)
    record_path = out.with_suffix(".train.json")  # written last: train-drawing.sh takes it for "done"
    record_path.write_text(json.dumps(record, indent=2) + "\n")
    print(f"{out.name}: {record['seconds_per_epoch']['train']:.2f} s/epoch training + "
          f"{record['seconds_per_epoch']['validation']:.2f} s validation; wall {record['wall_time_s']:.0f} s; "
          f"export max abs diff {max_abs_diff:.1e}; wrote {out}, {record_path.name}, {out.with_suffix('.loss.png').name}")
    return record


def _ended(epoch: int, epochs: int, end_at: int) -> str:
    return f"ended at epoch {epoch} of the {epochs}-epoch schedule as asked (--end-at {end_at})"


def selection_record(checkpoint: dict[str, Any]) -> dict[str, Any] | None:
    """The selection as the train JSON keeps it: split, every snapshot's score, the pick."""
    selection = checkpoint.get("selection")
    if not selection:
        return None
    pick = selection["pick"]
    return {
        "rule": "most successful trials on the split, ties broken by the lower validation loss; "
                "split disjoint from the reported protocol in conditions and seeds",
        "split": selection["split"],
        "every_epochs": checkpoint["recipe"].get("select_every"),
        "snapshots": selection["snapshots"],
        "pick": None if pick is None else {k: v for k, v in pick.items() if k != "state"},
    }


def training_record(checkpoint: dict[str, Any], out: Path, max_abs_diff: float) -> dict[str, Any]:
    history = checkpoint["history"]
    chosen = shipped(checkpoint)
    return {
        "model": out.name,
        "command_lines": checkpoint["command_lines"],
        "init_from": checkpoint.get("init_from"),
        "recipe": checkpoint["recipe"],
        "task": checkpoint["task"],
        "dataset": checkpoint["dataset"],
        "train_trials": checkpoint["train_trials"],
        "validation_trials": checkpoint["validation_trials"],
        "window_steps": checkpoint["window"],
        "batches_per_epoch": checkpoint["batches_per_epoch"],
        "epochs_used": len(history),
        "stopped": checkpoint["finished"],
        "best_epoch": checkpoint["best"]["epoch"],
        "best_val_loss": checkpoint["best"]["val_loss"],
        "shipped_epoch": chosen["epoch"],
        "shipped_val_loss": chosen["val_loss"],
        "selection": selection_record(checkpoint),
        "prime_steps": checkpoint["recipe"].get("prime_steps", 0),
        "validation": "MSE (normalised) of the run-time rollout over every phase offset of the validation trials",
        "wall_time_s": checkpoint["wall_time_s"],
        "seconds_per_epoch": {
            "train": float(np.mean([h["train_s"] for h in history])),
            "validation": float(np.mean([h["val_s"] for h in history])),
        },
        "threads": torch.get_num_threads(),
        "export_max_abs_diff": max_abs_diff,
        "versions": {"torch": torch.__version__, "numpy": np.__version__},
        "history": history,
    }


def plot_training(checkpoint: dict[str, Any], predicted: np.ndarray, recorded: np.ndarray,
                  normaliser: Normaliser, path: Path) -> None:
    """Loss curves, and the best epoch's run-time rollout of the first validation sequence
    against the recording: the values that command the slave (θ and τ of the last 9 outputs)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot

    recipe, history, best = checkpoint["recipe"], checkpoint["history"], checkpoint["best"]
    figure, (losses, angles, torques) = pyplot.subplots(3, 1, figsize=(8, 9), dpi=100)
    epochs = [h["epoch"] for h in history]
    losses.semilogy(epochs, [h["train_loss"] for h in history], label=f"train ({recipe['training']})")
    losses.semilogy(epochs, [h["val_loss"] for h in history], label="validation (run-time rollout)")
    losses.axvline(best["epoch"], color="grey", linestyle=":", label=f"best epoch {best['epoch']}")
    selection = checkpoint.get("selection")
    scored = [x for x in (selection or {}).get("snapshots", []) if x.get("skipped") is None]
    if scored:  # closed-loop success against epoch, on its own axis beside the losses
        success = losses.twinx()
        success.plot([x["epoch"] for x in scored], [x["successes"] / x["trials"] for x in scored], "o-",
                     color="tab:green", label=f"closed-loop success ({selection['split']['name']}, "
                                                  f"{scored[0]['trials']} trials)")
        success.plot([x["epoch"] for x in scored], [x["secondary"] for x in scored], "x:", color="tab:olive",
                     label="closed-loop secondary measure")
        pick = selection["pick"]
        success.axvline(pick["epoch"], color="tab:green", linestyle="--",
                        label=f"shipped: epoch {pick['epoch']} ({pick['successes']}/{pick['trials']})")
        success.set_ylim(-0.02, 1.02)
        success.set_ylabel("closed-loop success (fraction of the split)")
        success.legend(loc="lower left", fontsize="small")
    losses.set_xlabel("epoch")
    losses.set_ylabel("MSE (normalised)")
    losses.set_title(f"{path.name.removesuffix('.loss.png')}: {recipe['kind']}, "
                     f"{recipe['layers']}x{recipe['units']} LSTM")
    losses.legend()
    losses.grid(True, which="both", alpha=0.3)

    layout = contract.output_layout(recipe["kind"])
    columns = _columns(layout)
    predicted, recorded = (v * normaliser.span[columns] + normaliser.minimum[columns] for v in (predicted, recorded))
    seconds = np.arange(1, len(recorded) + 1) * contract.STEP_PERIOD_S
    command = len(layout) - 9  # the last 9 outputs: the slave's command values
    for axes, offset, unit in ((angles, 0, "rad"), (torques, 6, "N·m")):
        for joint in range(3):
            column = command + offset + joint
            line, = axes.plot(seconds, recorded[:, column], label=f"{layout[column]} recorded")
            axes.plot(seconds, predicted[:, column], color=line.get_color(), linestyle="--", label="predicted")
        axes.set_ylabel(unit)
        axes.grid(True, alpha=0.3)
        axes.legend(ncol=3, fontsize="small")
    angles.set_title(f"validation {checkpoint['validation_trials'][0]}, shipped epoch, run-time rollout")
    torques.set_xlabel("s")
    figure.tight_layout()
    figure.savefig(path)
    pyplot.close(figure)
