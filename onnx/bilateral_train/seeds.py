"""`python -m bilateral_train pick-seed NAME.train.json…`: which training seed of one variant to
ship, chosen the way a snapshot is chosen (`selection.better`: the pick's successes on the
selection split, then its secondary measure, then its validation loss), never on the reported
protocol. Every record must be the same recipe but for its seed, and selected on the same
split; otherwise the comparison would not be between seeds."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from .budget import BudgetError, load_record
from .selection import better

# What may differ between the runs compared: the seed, and where the files and data live.
_MAY_DIFFER = ("seed", "init_from", "data")


def comparable_recipe(recipe: dict[str, Any], defaults: dict[str, Any]) -> dict[str, Any]:
    """The recipe without what may differ between seeds of one variant, defaults filled in."""
    return {k: v for k, v in (defaults | recipe).items() if k not in _MAY_DIFFER}


class SeedPickError(Exception):
    """Records that cannot be compared as seeds of one variant."""


def _pick(path: Path, record: dict[str, Any]) -> dict[str, Any]:
    pick = (record.get("selection") or {}).get("pick")
    if pick is None:
        raise SeedPickError(f"{path}: not selected in closed loop (no selection pick), so it has no split score")
    return pick


def pick_seed(paths: list[Path]) -> tuple[Path, list[dict[str, Any]]]:
    """The winning record's path, and one row per record (seed, pick, score), in input order."""
    if not paths:
        raise SeedPickError("no records given")
    try:
        records = [load_record(p) for p in paths]
    except BudgetError as error:
        raise SeedPickError(str(error)) from error
    first_path, first = paths[0], records[0]
    from .train import recipe_defaults
    defaults = recipe_defaults()
    reference = comparable_recipe(first["recipe"], defaults)
    seen_seeds: dict[int, Path] = {}
    rows = []
    winner, winner_pick = None, None
    for path, record in zip(paths, records):
        pick = _pick(path, record)
        recipe = comparable_recipe(record["recipe"], defaults)
        # The split is part of the recipe (select_split): a run picked on another differs here.
        differ = sorted(k for k in set(reference) | set(recipe) if reference.get(k) != recipe.get(k))
        if differ:
            raise SeedPickError(f"{path}: not the recipe of {first_path} but for its seed "
                                f"(differs in {', '.join(differ)})")
        seed = record["recipe"]["seed"]
        if seed in seen_seeds:
            raise SeedPickError(f"{path}: seed {seed} again (also {seen_seeds[seed]})")
        seen_seeds[seed] = path
        rows.append({"path": path, "seed": seed, "pick": pick})
        if better(pick, winner_pick):
            winner, winner_pick = path, pick
    assert winner is not None
    return winner, rows


def report(winner: Path, rows: list[dict[str, Any]]) -> str:
    lines = ["| seed | record | split pick | successes | secondary | validation loss |",
             "|---|---|---|---|---|---|"]
    for row in rows:
        p = row["pick"]
        mark = " **(picked)**" if row["path"] == winner else ""
        secondary = p.get("secondary")
        lines.append(f"| {row['seed']}{mark} | `{row['path'].name}` | epoch {p['epoch']} | "
                     f"{p['successes']}/{p['trials']} | "
                     f"{'—' if secondary is None else f'{secondary:.3f}'} | {p['val_loss']:.3g} |")
    return "\n".join(lines)


def copy_winner(winner: Path, out: Path) -> list[Path]:
    """Copies the winner's model, record and loss picture to `out` (NAME.onnx) and beside it."""
    if out.suffix != ".onnx":
        raise SeedPickError(f"--out {out}: expected a .onnx file name")
    stem = winner.name.removesuffix(".train.json")
    source = winner.with_name(stem)
    written = []
    for suffix, required in ((".onnx", True), (".train.json", True), (".loss.png", False)):
        src = source.with_name(stem + suffix)
        if not src.is_file():
            if required:
                raise SeedPickError(f"{src}: missing (the winner's {suffix} file)")
            continue
        dst = out.with_name(out.name.removesuffix(".onnx") + suffix)
        shutil.copyfile(src, dst)
        written.append(dst)
    return written
