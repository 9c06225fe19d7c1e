"""`train … --adopt-from DIR`: a run that has been made already, under another name, by the very
recipe asked for, is taken over instead of trained again. A procedure's run (train-writing.sh:
one per letter, variant and seed) often repeats a pilot that found the recipe; retraining it
would cost its whole wall time (40 minutes a writing run) to get the same weights bit for bit,
since training is deterministic given the recipe, the data and the seed.

A finished checkpoint in DIR is adopted when its recipe equals this one's in every option (the
data compared by content, through the dataset's fingerprint, not by path) and, for a warm start,
when both started from the same checkpoint: the `--init-from` of this run, or the run that one
was adopted from, is the checkpoint the candidate started from. The copy keeps the candidate's
history, selection, wall time and command lines (so the budget counts what it really cost) and
records where it came from (`adopted_from`); the run then resumes from it as from its own
checkpoint, which re-exports the model and writes its record under this run's name."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

from .dataset import Dataset


class AdoptError(Exception):
    """The folder cannot be adopted from: it is not a folder, or more than one finished run in
    it is this recipe, so which to take is not clear."""


def origin(path: Path, checkpoint: dict[str, Any]) -> str:
    """The run a checkpoint is: the one it was adopted from, else itself (its resolved path)."""
    adopted = checkpoint.get("adopted_from")
    return adopted["checkpoint"] if adopted else str(path.resolve())


def _same_options(theirs: dict[str, Any], ours: dict[str, Any], defaults: dict[str, Any]) -> bool:
    # A record written before an option existed ran with that option's default; JSON made the
    # tuples lists, so both sides are compared as JSON would write them.
    ignored = ("data", "init_from")
    mine = json.loads(json.dumps({k: v for k, v in ours.items() if k not in ignored}))
    other = json.loads(json.dumps({k: theirs.get(k, defaults.get(k)) for k in mine}))
    return mine == other


def _checkpoint_of(record_path: Path) -> Path | None:
    stem = record_path.name.removesuffix(".train.json")
    for name in (f"{stem}.pt", f"{stem}.ckpt.pt"):
        if (candidate := record_path.with_name(name)).is_file():
            return candidate
    return None


def find(recipe: Any, dataset: Dataset, folder: Path, end_at: int | None = None) -> tuple[Path, dict[str, Any]] | None:
    """The finished checkpoint in `folder` made by `recipe` on `dataset` and ended where this run
    ends (`train --end-at`: a run ended early is another run of the same recipe), loaded; None
    if none."""
    from .train import load_checkpoint, recipe_defaults

    defaults = recipe_defaults()
    ours = asdict(recipe)
    wanted_init = None
    if recipe.init_from is not None:
        init = Path(recipe.init_from)
        wanted_init = origin(init, load_checkpoint(init)) if init.is_file() else str(init.resolve())
    fingerprint = dataset.fingerprint()
    matches = []
    for record_path in sorted(folder.glob("*.train.json")):
        try:
            record = json.loads(record_path.read_text())
        except (OSError, json.JSONDecodeError):
            continue  # not a training record this run could be; the folder may hold other files
        theirs = record.get("recipe")
        if not isinstance(theirs, dict) or not _same_options(theirs, ours, defaults):
            continue
        if (theirs.get("init_from") is None) != (wanted_init is None):
            continue
        path = _checkpoint_of(record_path)
        if path is None:
            continue
        checkpoint = load_checkpoint(path)
        if checkpoint.get("finished") is None or checkpoint.get("fingerprint") != fingerprint:
            continue
        if checkpoint.get("end_at") != end_at:
            continue
        if wanted_init is not None:
            started = Path(checkpoint["recipe"]["init_from"])
            if (origin(started, load_checkpoint(started)) if started.is_file() else str(started.resolve())) != wanted_init:
                continue
        matches.append((path, checkpoint))
    if len(matches) > 1:
        raise AdoptError(f"--adopt-from {folder}: {len(matches)} finished runs are this recipe ("
                         + ", ".join(p.name for p, _ in matches) + "); adopt one by hand (cp) or move the others")
    return matches[0] if matches else None


def adopt(recipe: Any, dataset: Dataset, folder: Path, checkpoint_path: Path,
          end_at: int | None = None) -> Path | None:
    """Copies the run of `recipe` found in `folder` to `checkpoint_path` (which must not exist),
    as this run's own checkpoint; returns where it came from, or None when there is none."""
    from .train import _save_atomically

    if not folder.is_dir():
        raise AdoptError(f"--adopt-from {folder}: not a folder")
    found = find(recipe, dataset, folder, end_at)
    if found is None:
        return None
    source, checkpoint = found
    checkpoint["adopted_from"] = {"checkpoint": origin(source, checkpoint),
                                  "init_from": checkpoint["recipe"].get("init_from")}
    # The same start, verified above, under this run's path, so that resuming finds no difference.
    checkpoint["recipe"] = asdict(recipe)
    _save_atomically(checkpoint, checkpoint_path)
    return source
