"""Demonstrations: loading and checking trial-*/samples.npy, the validation split, 20 ms
downsampling from every phase offset, and min-max normalisation (README, "Dataset format")."""

from __future__ import annotations

import hashlib
import json
import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .contract import RECORDS_PER_STEP, TASKS, VALUES, format_floats, parse_floats


class DatasetError(ValueError):
    """A demonstration folder or file that cannot be trained on; the message names the file."""


@dataclass(frozen=True, eq=False)
class Trial:
    source: Path  # the trial's samples.npy
    condition: str
    values: np.ndarray  # [records, 18] float64, columns in contract.VALUES order

    @property
    def name(self) -> str:
        return f"{self.source.parent.parent.name}/{self.source.parent.name}"


@dataclass(frozen=True)
class Dataset:
    task: str
    folders: tuple[Path, ...]
    train: tuple[Trial, ...]
    validation: tuple[Trial, ...]

    def fingerprint(self) -> str:
        """A hash of every trial's values and role, to check a resumed run sees the same data."""
        digest = hashlib.sha256()
        for role, trials in (("train", self.train), ("validation", self.validation)):
            for trial in trials:
                digest.update(f"{role}:{trial.name}:".encode())
                digest.update(np.ascontiguousarray(trial.values).tobytes())
        return digest.hexdigest()

    def describe(self) -> str:
        """One line for the model's bilateral.dataset key."""
        parts = []
        for folder in self.folders:
            mine = [t for t in (*self.train, *self.validation) if t.source.parent.parent == folder]
            held = [t.source.parent.name for t in self.validation if t.source.parent.parent == folder]
            conditions = Counter(t.condition for t in mine)
            listing = ", ".join(f"{c} x{n}" for c, n in sorted(conditions.items()))
            parts.append(
                f"{folder.name}: {len(mine)} trials ({listing}); "
                f"validation {', '.join(held) if held else 'none'}"
            )
        return f"task {self.task}; " + "; ".join(parts)


def load_samples(path: Path) -> np.ndarray:
    """Reads one samples.npy and returns its 18 values as [records, 18] float64, checked."""
    try:
        array = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as error:
        raise DatasetError(f"{path}: cannot read as a NumPy array ({error})") from error
    if array.dtype.names is None or array.ndim != 1:
        raise DatasetError(f"{path}: expected a 1-D structured array with named fields, got {array.dtype} {array.shape}")
    missing = [v for v in VALUES if v not in array.dtype.names]
    if missing:
        raise DatasetError(f"{path}: missing field(s) {', '.join(missing)} (README, 'Dataset format')")
    if "cycle" in array.dtype.names and len(array) > 1:
        steps = np.diff(array["cycle"].astype(np.int64))
        if np.any(steps != 1):
            at = int(np.argmax(steps != 1))
            raise DatasetError(
                f"{path}: field 'cycle' jumps from {array['cycle'][at]} to {array['cycle'][at + 1]} "
                f"at record {at + 1} (records must be consecutive 1 ms cycles)"
            )
    values = np.empty((len(array), len(VALUES)), dtype=np.float64)
    for column, name in enumerate(VALUES):
        try:
            values[:, column] = array[name]
        except (TypeError, ValueError) as error:
            raise DatasetError(f"{path}: field {name!r} is not numeric ({array.dtype[name]})") from error
        bad = ~np.isfinite(values[:, column])
        if bad.any():
            at = int(np.argmax(bad))
            raise DatasetError(
                f"{path}: field {name!r} is {values[at, column]} at record {at} "
                f"({int(bad.sum())} non-finite records)"
            )
    if len(values) < 2 * RECORDS_PER_STEP:
        raise DatasetError(f"{path}: only {len(values)} records; need at least {2 * RECORDS_PER_STEP} (two 20 ms steps)")
    return values


def _read_index(folder: Path) -> tuple[str, dict[str, dict[str, object]]]:
    index_path = folder / "index.json"
    if not index_path.is_file():
        raise DatasetError(f"{index_path}: missing (the folder's task and trial conditions are read from it)")
    try:
        index = json.loads(index_path.read_text())
    except json.JSONDecodeError as error:
        raise DatasetError(f"{index_path}: not valid JSON ({error})") from error
    task = index.get("task")
    if task not in TASKS:
        raise DatasetError(f"{index_path}: field 'task' is {task!r}, expected one of {list(TASKS)}")
    trials = index.get("trials")
    if not isinstance(trials, list):
        raise DatasetError(f"{index_path}: field 'trials' missing or not a list")
    entries: dict[str, dict[str, object]] = {}
    for entry in trials:
        if not isinstance(entry, dict) or not isinstance(entry.get("trial"), str):
            raise DatasetError(f"{index_path}: every entry of 'trials' needs a string field 'trial'")
        entries[entry["trial"]] = entry
    return task, entries


def condition_matches(condition: str, where: Sequence[str]) -> bool:
    """Whether a trial's `key=value,…` condition has every `key=value` of `where`."""
    pairs = set(condition.split(","))
    return all(w in pairs for w in where)


MASTER_TORQUE_COLUMNS = tuple(VALUES.index(f"tau_m{j}") for j in (1, 2, 3))


def smooth_master_torque(dataset: Dataset, sigma_s: float) -> Dataset:
    """The dataset with every trial's master torques smoothed by a zero-phase Gaussian of
    standard deviation `sigma_s` (the ends padded with their value). The writer's master
    torque carries its hand's tremor (a fifth of τm2's variance at 5–15 Hz), which no model
    can predict step by step; replayed without it, a demonstration writes the same letters."""
    if sigma_s <= 0:
        return dataset
    sigma = sigma_s * 1000.0  # in 1 ms records
    reach = int(math.ceil(4 * sigma))
    t = np.arange(-reach, reach + 1)
    kernel = np.exp(-0.5 * (t / sigma) ** 2)
    kernel /= kernel.sum()

    def smoothed(trial: Trial) -> Trial:
        values = trial.values.copy()
        for column in MASTER_TORQUE_COLUMNS:
            padded = np.pad(values[:, column], reach, mode="edge")
            values[:, column] = np.convolve(padded, kernel, mode="valid")
        return replace(trial, values=values)

    return replace(dataset, train=tuple(smoothed(t) for t in dataset.train),
                   validation=tuple(smoothed(t) for t in dataset.validation))


def load_dataset(folders: Sequence[Path], where: Sequence[str] = ()) -> Dataset:
    """Loads every trial of every folder whose condition has every `key=value` of `where`
    (e.g. `letter=A`); holds out the last trial of each condition (that has two or more) for
    validation. Trials that index.json marks unsuccessful are left out."""
    for w in where:
        if w.count("=") != 1 or "," in w or w.startswith("=") or w.endswith("="):
            raise DatasetError(f"--where {w!r}: expected one KEY=VALUE, e.g. letter=A")
    trials: list[Trial] = []
    tasks: dict[str, Path] = {}
    for folder in folders:
        folder = folder.resolve()
        if not folder.is_dir():
            raise DatasetError(f"{folder}: not a folder")
        task, entries = _read_index(folder)
        tasks.setdefault(task, folder)
        paths = sorted(folder.glob("trial-*/samples.npy"))
        if not paths:
            raise DatasetError(f"{folder}: no trial-*/samples.npy found")
        for path in paths:
            entry = entries.get(path.parent.name)
            if entry is None:
                raise DatasetError(f"{folder / 'index.json'}: no entry for {path.parent.name}")
            if entry.get("success") is False:
                print(f"note: {path.parent}: left out, index.json marks it unsuccessful")
                continue
            condition = entry.get("condition")
            if not isinstance(condition, str):
                raise DatasetError(f"{folder / 'index.json'}: {path.parent.name} has no string field 'condition'")
            if not condition_matches(condition, where):
                continue
            trials.append(Trial(path, condition, load_samples(path)))
    if where and not trials:
        raise DatasetError(f"{', '.join(str(f) for f in folders)}: no trial has {' and '.join(where)}")
    if len(tasks) > 1:
        raise DatasetError("folders of different tasks: " + ", ".join(f"{t} ({p})" for t, p in tasks.items()))
    validation = []
    for condition in dict.fromkeys(t.condition for t in trials):
        same = [t for t in trials if t.condition == condition]
        if len(same) >= 2:
            validation.append(same[-1])
    if not validation:
        raise DatasetError(
            f"{', '.join(str(f) for f in folders)}: no condition has two trials, "
            "so none can be held out for validation"
        )
    train = [t for t in trials if t not in validation]
    return Dataset(next(iter(tasks)), tuple(f.resolve() for f in folders), tuple(train), tuple(validation))


def downsample(values: np.ndarray) -> list[np.ndarray]:
    """The 20 sequences at 20 ms, one per phase offset 0 … 19 ms, each [samples, 18]."""
    return [values[offset::RECORDS_PER_STEP] for offset in range(RECORDS_PER_STEP)]


@dataclass(frozen=True)
class Normaliser:
    """Per-value min-max over the training set; values round-trip the metadata's %.9g text so
    training uses exactly the numbers the runtime parses."""

    minimum: np.ndarray  # [18]
    maximum: np.ndarray  # [18]

    @classmethod
    def fit(cls, trials: Sequence[Trial]) -> Normaliser:
        stacked = np.concatenate([t.values for t in trials])
        minimum = np.array(parse_floats(format_floats(stacked.min(axis=0))))
        maximum = np.array(parse_floats(format_floats(stacked.max(axis=0))))
        return cls(minimum, maximum)

    @property
    def span(self) -> np.ndarray:
        span = self.maximum - self.minimum
        return np.where(span == 0.0, 1.0, span)

    def normalise(self, values: np.ndarray) -> np.ndarray:
        return ((values - self.minimum) / self.span).astype(np.float32)


# Letters per writing demonstration, and the segments of the simulated operator's plan
# (services/sim/src/plan.rs, build_writing): segment 0 is the lead-in (pen down on the first
# letter's first point), each letter's strokes follow, and every stroke but the very first
# comes with 4 segments in front of it (move over, descend, approach, press); a final hold
# ends the plan. So a plan of S segments has p = (S + 2) / 4 per letter (letter 0 has p - 4,
# segments 1 … p - 4), and letter n >= 1 presses on its first point in segment n·p — the state a
# trial starts in at t = 0, there on the letter before.
WRITING_LETTERS = 4
_TRANSITION_SEGMENTS = 4


def _recorded_field(path: Path, field: str, needed_for: str) -> np.ndarray:
    """One field of a samples.npy, or a DatasetError naming the file and what needed it."""
    try:
        array = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as error:
        raise DatasetError(f"{path}: cannot read as a NumPy array ({error})") from error
    if array.dtype.names is None or field not in array.dtype.names:
        raise DatasetError(f"{path}: no field '{field}', so no {needed_for}")
    return array[field]


def letter_start_records(path: Path) -> list[int]:
    """The 1 ms records at which the letters of a writing demonstration start (record 0, then
    where the pen presses on each later letter's first point), from samples.npy's plan_segment."""
    segment = _recorded_field(path, "plan_segment", "letter starts (--window-starts letters)").astype(np.int64)
    total = int(segment.max()) + 1
    if (total + 2) % WRITING_LETTERS or (total + 2) // WRITING_LETTERS <= _TRANSITION_SEGMENTS:
        raise DatasetError(
            f"{path}: plan_segment runs 0 … {total - 1}, which is not {WRITING_LETTERS} letters of a writing "
            "plan (--window-starts letters needs a writing demonstration)"
        )
    per_letter = (total + 2) // WRITING_LETTERS
    records = [0]
    for letter in range(1, WRITING_LETTERS):
        at = np.flatnonzero(segment >= letter * per_letter)
        if len(at):
            records.append(int(at[0]))
    return records


# A stroke is the pen on the paper at least this long; the writer's pen brushes the paper for
# 9–13 ms while it lands, which is not a stroke …
STROKE_DOWN_RECORDS = 50
# … and a stroke starts a new one (after a lift) only if the last stroke ended this long before
# (the writer lifts 0.5–0.8 s between strokes).
STROKE_LIFT_RECORDS = 300


def pen_down_runs(marking: np.ndarray, min_records: int = STROKE_DOWN_RECORDS) -> list[tuple[int, int]]:
    """(first record, record after the last) of every stroke: the pen on the paper at least
    `min_records`."""
    down = np.concatenate(([False], marking.astype(bool), [False]))
    edges = np.flatnonzero(down[1:] != down[:-1])  # in the original records: starts, ends, …
    return [(int(b), int(e)) for b, e in zip(edges[::2], edges[1::2]) if e - b >= min_records]


def stroke_start_records(path: Path) -> list[int]:
    """The 1 ms records at which the strokes of a demonstration start after a pen lift: where
    the pen comes down on the paper (samples.npy's `marking`) and stays down at least
    STROKE_DOWN_RECORDS, at least STROKE_LIFT_RECORDS after the last such stroke ended (the
    trial's first stroke counts)."""
    marking = _recorded_field(path, "marking", "stroke starts (--stroke-start-weight)")
    starts = []
    last_end = -STROKE_LIFT_RECORDS
    for begin, end in pen_down_runs(marking):
        if begin - last_end >= STROKE_LIFT_RECORDS:
            starts.append(begin)
        last_end = end
    return starts


def stroke_end_records(path: Path) -> list[int]:
    """The 1 ms records at which the strokes of a demonstration end in a pen lift: the first
    record off the paper after a stroke (as in `stroke_start_records`) when the next stroke
    starts at least STROKE_LIFT_RECORDS later, or none does (the pen brushing the paper again
    during the lift is not a stroke)."""
    marking = _recorded_field(path, "marking", "stroke ends (--stroke-end-weight)")
    strokes = pen_down_runs(marking)
    ends = []
    for k, (_, end) in enumerate(strokes):
        if end >= len(marking):
            continue  # still down when the recording stopped: no lift recorded
        if k + 1 == len(strokes) or strokes[k + 1][0] - end >= STROKE_LIFT_RECORDS:
            ends.append(end)
    return ends
