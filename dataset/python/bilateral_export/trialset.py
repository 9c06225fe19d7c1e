"""Reading a recorded set folder: ``index.json``, ``schema.json`` and each trial's samples.

A set is what ``bilateral teleop`` (demonstrations) or ``bilateral run`` (a model driving the
slave alone; ``index.json`` then has ``model``) writes. Lost trials have no folder and are
skipped with a note; anything else missing or malformed is an ExportError naming the file.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ExportError
from .schema import INDEX, SAMPLES_FILE, Schema, load_schema, read_json_object

INDEX_FILE = "index.json"


@dataclass(frozen=True)
class Trial:
    """One finished trial of a set, as ``index.json`` lists it."""

    set_dir: Path
    name: str
    condition: str
    seed: int | None
    success: bool

    @property
    def samples_path(self) -> Path:
        """Where the trial's 1 ms records are."""
        return self.set_dir / self.name / SAMPLES_FILE


@dataclass(frozen=True)
class TrialSet:
    """A set folder: its task, whether a model drove it, its schema and its trials."""

    path: Path
    task: str
    model: dict[str, Any] | None
    clock: str | None
    schema: Schema
    trials: tuple[Trial, ...]
    lost: tuple[str, ...] = field(default=())

    @property
    def autonomous(self) -> bool:
        """A model drove the slave (``bilateral run``): the action is the slave command."""
        return self.model is not None


def load_set(set_dir: Path, fallback_schema: Path | None = None) -> TrialSet:
    """Reads a set's index and schema and checks every listed trial has its samples."""
    if not set_dir.is_dir():
        raise ExportError(
            f"{set_dir}: not a folder (expected a set written by bilateral teleop/run)"
        )
    index_path = set_dir / INDEX_FILE
    if not index_path.is_file():
        raise ExportError(f"{index_path}: missing (is {set_dir} a set folder?)")
    index = read_json_object(index_path)
    schema = load_schema(set_dir, fallback_schema)
    task = index.get("task")
    if not isinstance(task, str) or not task:
        raise ExportError(f"{index_path}: 'task' must be a non-empty string")
    model = index.get("model")
    if model is not None and not isinstance(model, dict):
        raise ExportError(f"{index_path}: 'model' must be an object when present")
    entries = index.get("trials")
    if not isinstance(entries, list):
        raise ExportError(f"{index_path}: 'trials' must be a list")
    trials: list[Trial] = []
    lost: list[str] = []
    for i, entry in enumerate(entries):
        trial = _trial(entry, i, set_dir, index_path)
        if trial is None:
            lost.append(_lost_note(entry))
        else:
            trials.append(trial)
    clock = index.get("clock")
    if trials:
        schema = schema.matching(_field_names(trials[0].samples_path))
    return TrialSet(
        path=set_dir,
        task=task,
        model=model,
        clock=clock if isinstance(clock, str) else None,
        schema=schema,
        trials=tuple(trials),
        lost=tuple(lost),
    )


def _field_names(path: Path) -> tuple[str, ...]:
    """The fields a samples file holds (header only; the full check comes with the data)."""
    try:
        array = np.load(path, mmap_mode="r", allow_pickle=False)
    except (OSError, ValueError) as e:
        raise ExportError(f"{path}: not a readable .npy file ({e})") from None
    return tuple(array.dtype.names or ())


def _trial(entry: Any, i: int, set_dir: Path, index_path: Path) -> Trial | None:
    """One ``trials[i]`` entry as a Trial, or None for a lost trial (it has no folder)."""
    where = f"{index_path}: trials[{i}]"
    if not isinstance(entry, dict):
        raise ExportError(f"{where}: expected an object")
    name = entry.get("trial")
    if not isinstance(name, str) or not name or "/" in name or name in (".", ".."):
        raise ExportError(f"{where}: 'trial' must be a folder name, found {name!r}")
    if entry.get("lost"):
        return None
    folder = set_dir / name
    if not folder.is_dir():
        raise ExportError(f"{folder}: listed in {index_path} but missing")
    if not (folder / SAMPLES_FILE).is_file():
        raise ExportError(f"{folder / SAMPLES_FILE}: missing (trial {name} has no samples)")
    seed = entry.get("seed")
    return Trial(
        set_dir=set_dir,
        name=name,
        condition=str(entry.get("condition", "")),
        seed=seed if isinstance(seed, int) and not isinstance(seed, bool) else None,
        success=bool(entry.get("success", False)),
    )


def _lost_note(entry: dict[str, Any]) -> str:
    """``trial-NNN (why it was lost)``, for the note the command line prints."""
    return f"{entry['trial']} ({entry['lost']})"


def load_samples(trial: Trial, schema: Schema) -> np.ndarray:
    """The trial's ``samples.npy``, memory-mapped, checked against the schema and gap-free."""
    path = trial.samples_path
    try:
        array = np.load(path, mmap_mode="r", allow_pickle=False)
    except (OSError, ValueError) as e:
        raise ExportError(f"{path}: not a readable .npy file ({e})") from None
    if array.dtype.names is None or array.ndim != 1:
        raise ExportError(
            f"{path}: expected a 1-D structured array, found {array.dtype} {array.shape}"
        )
    _check_fields(array, schema, path)
    if len(array) == 0:
        raise ExportError(f"{path}: has no records")
    _check_gap_free(np.asarray(array[schema.one_of_role(INDEX).name]), path)
    return array


def _check_fields(array: np.ndarray, schema: Schema, path: Path) -> None:
    """The file's fields must be exactly the schema's, with the schema's dtypes."""
    names = set(array.dtype.names or ())
    missing = [f.name for f in schema.fields if f.name not in names]
    if missing:
        raise ExportError(
            f"{path}: lacks fields that {schema.path} describes: {', '.join(missing)}"
        )
    described = {f.name for f in schema.fields}
    extra = [n for n in array.dtype.names or () if n not in described]
    if extra:
        raise ExportError(f"{path}: has fields {schema.path} does not describe: {', '.join(extra)}")
    for f in schema.fields:
        found = array.dtype[f.name]
        if found != f.dtype:
            raise ExportError(
                f"{path}: field {f.name} is {found.str}, but {schema.path} says {f.dtype.str}"
            )


def _check_gap_free(cycles: np.ndarray, path: Path) -> None:
    """Rows are one per control cycle; a gap would make every later timestamp wrong."""
    steps = np.diff(cycles.astype(np.int64))
    bad = np.flatnonzero(steps != 1)
    if bad.size:
        k = int(bad[0])
        raise ExportError(
            f"{path}: cycles are not consecutive: row {k + 1} has cycle {int(cycles[k + 1])} "
            f"after {int(cycles[k])}"
        )
