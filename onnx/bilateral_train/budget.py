"""`python -m bilateral_train budget FILE.train.json… [RACE.race.json…]`: the training budget as a
markdown table, one row per model (epochs used and why it stopped, best epoch, validation loss,
wall time, seconds per epoch), and the totals: core time (the sum of the runs) and, per task,
what the runs cost when the scripts run two at a time on a 2-core machine. A seed race's record
adds what its seeds that stopped at the round cost up to it (they have no training record)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


class BudgetError(Exception):
    """A file that is not a training record (NAME.train.json written by `train`)."""


_FIELDS = ("model", "task", "recipe", "epochs_used", "stopped", "best_epoch", "best_val_loss",
           "wall_time_s", "seconds_per_epoch", "train_trials")


def _read_json(path: Path) -> dict[str, Any]:
    try:
        return json.loads(path.read_text())
    except OSError as error:
        raise BudgetError(f"{path}: cannot read ({error.strerror})") from error
    except json.JSONDecodeError as error:
        raise BudgetError(f"{path}: not valid JSON ({error})") from error


def load_record(path: Path) -> dict[str, Any]:
    record = _read_json(path)
    missing = [f for f in _FIELDS if f not in record]
    if missing:
        raise BudgetError(f"{path}: not a training record, no field {', '.join(missing)}")
    return record


def _shipped(record: dict[str, Any]) -> str:
    """Which snapshot the model ships: the closed-loop pick with its score, or the best epoch."""
    pick = (record.get("selection") or {}).get("pick")
    if pick is None:
        return "best validation"
    split = record["selection"]["split"]["name"]
    return f"closed-loop pick: epoch {pick['epoch']}, {pick['successes']}/{pick['trials']} on {split}"


def _race_losers(path: Path, recorded: set[str]) -> tuple[str, int, float]:
    """A race record's task, how many of its seeds stopped at the round, and their cost to it;
    a seed whose whole run is among the records (`recorded`: model names) counts there instead."""
    race = _read_json(path)
    if not {"task", "runs", "round_epoch"} <= race.keys():
        raise BudgetError(f"{path}: not a seed race's record (written by `race --out`)")
    losers = [r for r in race["runs"] if not r["survives"] and _model_name(r["run"]) not in recorded]
    return race["task"], len(losers), sum(r["seconds_to_round"] for r in losers)


def _model_name(run: str) -> str:
    """The model a race's run (NAME.pt or NAME.train.json) trains: NAME.onnx."""
    name = Path(run).name
    return name.removesuffix(".train.json").removesuffix(".pt") + ".onnx"


def table(paths: list[Path]) -> str:
    records = [load_record(p) for p in paths if not p.name.endswith(".race.json")]
    recorded = {r["model"] for r in records}
    races = [_race_losers(p, recorded) for p in paths if p.name.endswith(".race.json")]
    lines = [
        "| model | layers × units | window | train trials | epochs used | best epoch | best validation loss | wall time | s/epoch (train + validation) | shipped |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    per_task: dict[str, float] = {}
    for r in records:
        recipe = r["recipe"]
        spe = r["seconds_per_epoch"]
        lines.append(
            f"| `{r['model']}` | {recipe['layers']} × {recipe['units']} | {recipe['window']} "
            f"| {len(r['train_trials'])} | {r['epochs_used']} ({r['stopped']}) | {r['best_epoch']} "
            f"| {r['best_val_loss']:.3g} | {r['wall_time_s']:.0f} s "
            f"| {spe['train']:.2f} + {spe['validation']:.2f} s | {_shipped(r)} |"
        )
        per_task[r["task"]] = per_task.get(r["task"], 0.0) + r["wall_time_s"]
    lines.append("")
    for task, losers, seconds in races:
        per_task[task] = per_task.get(task, 0.0) + seconds
    if races:
        lines.append(f"- seed races: {sum(n for _, n, _ in races)} runs stopped at their round, "
                     f"{sum(s for _, _, s in races) / 60:.1f} min of one core to it (counted in the totals below)")
    total = sum(per_task.values())
    for task, seconds in per_task.items():
        lines.append(f"- {task}: {seconds / 60:.1f} min of one core")
    lines.append(f"- all {len(records)} models: {total / 60:.1f} min of one core "
                 f"({total / 3600:.2f} h); two runs at a time on 2 cores: about {total / 120:.0f} min of wall time")
    return "\n".join(lines)
