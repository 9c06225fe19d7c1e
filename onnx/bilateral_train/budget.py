"""`python -m bilateral_train budget FILE.train.json…`: the training budget as a markdown table,
one row per model (epochs used and why it stopped, best epoch, validation loss, wall time,
seconds per epoch), and the totals: core time (the sum of the runs) and, per task, what the
runs cost when the scripts run two at a time on a 2-core machine."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


class BudgetError(Exception):
    """A file that is not a training record (NAME.train.json written by `train`)."""


_FIELDS = ("model", "task", "recipe", "epochs_used", "stopped", "best_epoch", "best_val_loss",
           "wall_time_s", "seconds_per_epoch", "train_trials")


def load_record(path: Path) -> dict[str, Any]:
    try:
        record = json.loads(path.read_text())
    except OSError as error:
        raise BudgetError(f"{path}: cannot read ({error.strerror})") from error
    except json.JSONDecodeError as error:
        raise BudgetError(f"{path}: not valid JSON ({error})") from error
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


def table(paths: list[Path]) -> str:
    records = [load_record(p) for p in paths]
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
    total = sum(per_task.values())
    lines.append("")
    for task, seconds in per_task.items():
        lines.append(f"- {task}: {seconds / 60:.1f} min of one core")
    lines.append(f"- all {len(records)} models: {total / 60:.1f} min of one core "
                 f"({total / 3600:.2f} h); two runs at a time on 2 cores: about {total / 120:.0f} min of wall time")
    return "\n".join(lines)
