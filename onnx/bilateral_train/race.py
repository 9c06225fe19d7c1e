"""`python -m bilateral_train race --epoch R --keep K --out PREFIX-VARIANT.race.json RUN…`: a seed
race (successive halving) among the training seeds of one variant. Every seed trains to epoch R
(`train --pause-at R`, the learning-rate schedule still that of the whole run); only the K seeds
whose best closed-loop snapshot up to epoch R scores best on the split (`selection.better`:
successes, then the secondary measure, then the validation loss) train on to the end, and the
variant's seed is then picked among them (`pick-seed`). Why: one seed in five writes well, and
the split tells which by epoch 100–200 (onnx/retrain/README.md, twenty-second sitting); training
all five to the end cost twice the issue's budget.

A RUN is a paused checkpoint (NAME.pt) or a finished run's record (NAME.train.json; a run that
went past R, e.g. one trained before the race existed, competes with its snapshots up to R).
Every run must be the same recipe but for its seed, selected on the same split."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .budget import BudgetError, load_record
from .seeds import comparable_recipe
from .selection import better


class RaceError(Exception):
    """Runs that cannot race: not the same recipe, not yet at the round, or never scored."""


def _load(path: Path) -> dict[str, Any]:
    """The parts of a checkpoint or a record the race needs."""
    if not path.is_file():
        raise RaceError(f"{path}: no such run (train every seed of the teacher-forcing variant to the round first)")
    if path.name.endswith(".train.json"):
        try:
            record = load_record(path)
        except BudgetError as error:
            raise RaceError(str(error)) from error
        snapshots = (record.get("selection") or {}).get("snapshots")
        return {"task": record["task"], "recipe": record["recipe"], "epoch": record["epochs_used"], "finished": record["stopped"],
                "snapshots": snapshots, "history": record.get("history", []), "split": (record.get("selection") or {}).get("split")}
    if path.suffix == ".pt":
        from .train import ConfigError, load_checkpoint
        try:
            checkpoint = load_checkpoint(path)
        except ConfigError as error:
            raise RaceError(str(error)) from error
        selection = checkpoint.get("selection") or {}
        # As a record keeps it (tuples become lists), so that a checkpoint and a record compare.
        recipe = json.loads(json.dumps(checkpoint["recipe"]))
        return {"task": checkpoint["task"], "recipe": recipe, "epoch": checkpoint["epoch"], "finished": checkpoint["finished"],
                "snapshots": selection.get("snapshots"), "history": checkpoint["history"], "split": selection.get("split")}
    raise RaceError(f"{path}: expected a checkpoint (.pt) or a training record (.train.json)")


def race(paths: list[Path], round_epoch: int, keep: int) -> dict[str, Any]:
    """The race's result: one row per run (input order) with its best snapshot up to the round and
    its cost to the round, and the surviving seeds, best first."""
    if not paths:
        raise RaceError("no runs given")
    if round_epoch < 1 or keep < 1:
        raise RaceError(f"--epoch and --keep must be at least 1 (got {round_epoch}, {keep})")
    from .train import recipe_defaults
    defaults = recipe_defaults()
    runs = [(path, _load(path)) for path in paths]
    first_path, first = runs[0]
    reference = comparable_recipe(first["recipe"], defaults)
    rows: list[dict[str, Any]] = []
    seen: dict[int, Path] = {}
    for path, run in runs:
        recipe = comparable_recipe(run["recipe"], defaults)
        differ = sorted(k for k in set(reference) | set(recipe) if reference.get(k) != recipe.get(k))
        if differ:
            raise RaceError(f"{path}: not the recipe of {first_path} but for its seed (differs in {', '.join(differ)})")
        seed = run["recipe"]["seed"]
        if seed in seen:
            raise RaceError(f"{path}: seed {seed} again (also {seen[seed]})")
        seen[seed] = path
        if run["epoch"] < round_epoch and run["finished"] is None:
            raise RaceError(f"{path}: at epoch {run['epoch']}, not yet at the race's round (epoch {round_epoch}); "
                            f"train it with --pause-at {round_epoch} first")
        if not run["snapshots"]:
            raise RaceError(f"{path}: no closed-loop snapshot (trained without --select-every), nothing to race on")
        best = None
        for snapshot in run["snapshots"]:
            if snapshot["epoch"] <= round_epoch and better(snapshot, best):
                best = snapshot
        if best is None:
            raise RaceError(f"{path}: no snapshot scored by epoch {round_epoch} (the first at epoch "
                            f"{run['snapshots'][0]['epoch']}); race at a later epoch")
        cost = sum(h["train_s"] + h["val_s"] + h.get("select_s", 0.0) for h in run["history"] if h["epoch"] <= round_epoch)
        rows.append({"seed": seed, "run": str(path), "epoch_reached": run["epoch"],
                     "best": {k: best[k] for k in ("epoch", "successes", "trials", "secondary", "val_loss") if k in best},
                     "seconds_to_round": cost})
    order: list[dict[str, Any]] = []
    left = rows[:]
    while left:
        winner = None
        for row in left:
            if winner is None or better(row["best"], winner["best"]):
                winner = row
        order.append(winner)
        left = [r for r in left if r is not winner]
    survivors = [r["seed"] for r in order[:keep]]
    for row in rows:
        row["survives"] = row["seed"] in survivors
    split = first["split"] or {}
    return {"task": first["task"], "round_epoch": round_epoch, "keep": keep, "split": split.get("name"),
            "rule": "the K seeds whose best snapshot up to the round scores best on the split (successes, "
                    "secondary measure, validation loss) train on; the others stop at the round",
            "runs": rows, "survivors": survivors}


def report(result: dict[str, Any]) -> str:
    lines = [f"seed race at epoch {result['round_epoch']} on {result['split']}, {result['keep']} go on:", "",
             "| seed | best snapshot up to the round | successes | secondary | validation loss | cost to the round | goes on |",
             "|---|---|---|---|---|---|---|"]
    for row in result["runs"]:
        b = row["best"]
        secondary = b.get("secondary")
        lines.append(f"| {row['seed']} | epoch {b['epoch']} | {b['successes']}/{b['trials']} | "
                     f"{'—' if secondary is None else f'{secondary:.3f}'} | {b['val_loss']:.3g} | "
                     f"{row['seconds_to_round'] / 60:.1f} min | {'yes' if row['survives'] else 'no'} |")
    lines += ["", "survivors: " + " ".join(str(s) for s in result["survivors"])]
    return "\n".join(lines)


def write(result: dict[str, Any], out: Path) -> None:
    if not out.name.endswith(".race.json"):
        raise RaceError(f"--out {out}: expected a NAME.race.json file name")
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.name + ".partial")
    partial.write_text(json.dumps(result, indent=2) + "\n")
    partial.replace(out)
