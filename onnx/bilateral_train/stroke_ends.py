"""`python -m bilateral_train stroke-ends FOLDER…`: where each inked stroke of a trial ends
against where the slave's position command stood at that instant: the tip of `theta_cmd`
(the model's virtual master in autonomous trials, the master in teleoperation), or of
`theta_m` in recordings without it.

In a demonstration the ink of letter A's legs ends 0–0.6 mm short of the master, 10–30 ms
after it stops. In closed loop the slave follows the model's velocity and torque commands as
well as its position: where those do not stop with the position, the pen slides on until the
lift, and letter A's first leg ran 4.7 mm (55 mm paper) and 7.5 mm (65 mm) past its command
on average, up to 12 mm, out of the outline (retrain/README.md, fourteenth sitting). `past` is the
signed distance from the commanded tip to the end of the ink along the stroke's direction
(positive: the ink ran beyond the command)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .dataset import pen_down_runs
from .kinematics import tip

# A stroke is an inked run at least this long (1 ms samples): shorter runs are touch-downs.
MIN_STROKE_SAMPLES = 100


class StrokeEndsError(ValueError):
    """A samples.npy without the fields a stroke's end is read from."""


def stroke_ends(trial: Path, count: int) -> dict[str, Any]:
    """The first `count` strokes of `trial`: start and end time, ink length, and how far the
    ink ended past the commanded (or master) tip, m."""
    samples = np.load(trial / "samples.npy")
    names = samples.dtype.names or ()
    source = "theta_cmd" if "theta_cmd1" in names else "theta_m"
    needed = [f"{source}{j}" for j in (1, 2, 3)] + ["tip_s_x", "tip_s_y", "marking", "time_s", "paper_height_m"]
    missing = [n for n in needed if n not in names]
    if missing:
        raise StrokeEndsError(f"{trial / 'samples.npy'}: no {', '.join(missing)} (not a recorded trial?)")
    command = tip(np.stack([samples[f"{source}{j}"] for j in (1, 2, 3)], axis=1))[:, :2]
    ink = np.stack([samples["tip_s_x"], samples["tip_s_y"]], axis=1)
    rows = []
    for first, end in pen_down_runs(samples["marking"], MIN_STROKE_SAMPLES)[:count]:
        last = end - 1
        along = ink[last] - ink[first]
        length = float(np.linalg.norm(along))
        direction = along / length if length > 0 else np.zeros(2)
        gap = ink[last] - command[last]
        rows.append({
            "start_s": float(samples["time_s"][first]),
            "end_s": float(samples["time_s"][last]),
            "ink_m": float(np.linalg.norm(np.diff(ink[first:last + 1], axis=0), axis=1).sum()),
            "past_m": float(gap @ direction),
        })
    return {"trial": str(trial), "command": source, "paper_height_m": float(samples["paper_height_m"][0]),
            "strokes": rows}


def by_paper_height(trials: Sequence[dict[str, Any]]) -> list[tuple[float, list[dict[str, Any]]]]:
    """The trials (each with its `paper_height_m`) grouped by paper height in mm, lowest first."""
    groups: dict[float, list[dict[str, Any]]] = {}
    for t in trials:
        groups.setdefault(round(t["paper_height_m"] * 1e3, 1), []).append(t)
    return sorted(groups.items())


def report(trials: Sequence[dict[str, Any]], count: int) -> str:
    lines = [f"the first {count} strokes of each trial: ink end past the slave's position command along the "
             "stroke, mm (the command: theta_cmd, else theta_m)"]
    for height, group in by_paper_height(trials):
        lines.append(f"  paper at {height:g} mm, {len(group)} trials")
        for k in range(count):
            past = [t["strokes"][k]["past_m"] * 1e3 for t in group if len(t["strokes"]) > k]
            if past:
                lines.append(f"    stroke {k + 1}: mean {np.mean(past):+.1f}, max {np.max(past):+.1f} "
                             f"({len(past)} trials)")
        for t in group:
            cells = " ".join(f"{s['start_s']:.2f}-{s['end_s']:.2f}s {s['ink_m'] * 1e3:.0f}mm {s['past_m'] * 1e3:+.1f}"
                             for s in t["strokes"])
            lines.append(f"    {t['trial']} ({t['command']}): {cells or 'no stroke'}")
    return "\n".join(lines)
