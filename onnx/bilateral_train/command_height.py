"""`python -m bilateral_train command-height FOLDER…`: how far above or below the paper a
model's command holds the tool tip while the pen writes, per trial of closed-loop runs (the
trial folders of `bilateral run` or `bilateral eval`, with `samples.npy`).

In 4ch bilateral control the slave's position command is the master's (the virtual master's
for sm2sm) position: a demonstration's master presses the pen 0–2 mm into the sheet, and a
model whose commanded tip stands centimetres above the paper while the pen still writes (the
force command holding it down) is writing the letter of another paper height. Letter B's
models fell at 65 mm into the 55 or 75 mm demonstrations' motion so (retrain/README.md,
thirteenth sitting)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .kinematics import tip


class CommandHeightError(ValueError):
    """A folder without trials, or a samples.npy without the commanded θ."""


def trial_folders(folders: Sequence[Path]) -> list[Path]:
    """Every folder with a samples.npy at or below each of `folders` (a trial, a set, an eval)."""
    found: list[Path] = []
    for folder in folders:
        if not folder.is_dir():
            raise CommandHeightError(f"{folder}: no such folder")
        here = sorted(p.parent for p in folder.rglob("samples.npy"))
        if not here:
            raise CommandHeightError(f"{folder}: no trial folder (samples.npy) in it")
        found += here
    return found


def command_height(trial: Path, from_s: float, to_s: float) -> dict[str, Any]:
    """The commanded tip's height above the paper, m, over the inked steps in [from_s, to_s)."""
    samples = np.load(trial / "samples.npy")
    missing = [n for n in ("theta_cmd1", "theta_cmd2", "theta_cmd3", "paper_height_m", "marking", "time_s")
               if n not in (samples.dtype.names or ())]
    if missing:
        raise CommandHeightError(f"{trial / 'samples.npy'}: no {', '.join(missing)} (not a recorded trial?)")
    paper = samples["paper_height_m"]
    inked = (samples["time_s"] >= from_s) & (samples["time_s"] < to_s) & (samples["marking"] != 0)
    row: dict[str, Any] = {"trial": str(trial), "paper_height_m": float(paper[0]), "inked_steps": int(inked.sum())}
    if inked.any():
        theta = np.stack([samples[f"theta_cmd{j}"] for j in (1, 2, 3)], axis=1)[inked]
        above = tip(theta)[:, 2] - paper[inked]
        row |= {"mean_m": float(above.mean()), "min_m": float(above.min()), "max_m": float(above.max())}
    return row


def report(rows: Sequence[dict[str, Any]], from_s: float, to_s: float) -> str:
    lines = [f"commanded tip above the paper while the pen writes, {from_s:g} … {to_s:g} s (mm: mean [min, max])"]
    by_height: dict[float, list[dict[str, Any]]] = {}
    for row in rows:
        by_height.setdefault(round(row["paper_height_m"] * 1e3, 1), []).append(row)
    for height, group in sorted(by_height.items()):
        inked = [r for r in group if "mean_m" in r]
        means = " ".join(f"{r['mean_m'] * 1e3:+.1f}" for r in inked)
        lines.append(f"  paper at {height:g} mm, {len(group)} trials ({len(group) - len(inked)} without ink): {means}")
        for r in inked:
            lines.append(f"    {r['trial']}: {r['mean_m'] * 1e3:+.1f} [{r['min_m'] * 1e3:+.1f}, {r['max_m'] * 1e3:+.1f}]")
    return "\n".join(lines)
