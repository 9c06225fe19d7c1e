"""A tiny demonstration folder in the recorder's format (docs/demonstrations.md, "Dataset format"): index.json
and trial-NNN/samples.npy with the 18 values the training reads, plus `cycle` and `time_s`."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from bilateral_train.contract import VALUES


def trial_records(condition: int, seconds: float, seed: int) -> np.ndarray:
    """Smooth joint motion whose phase depends on the condition; the master leads the slave
    by 10 ms and mirrors its torque, like a bilateral demonstration."""
    records = int(round(seconds * 1000)) + 1
    dtype = [("cycle", "<u8"), ("time_s", "<f8")] + [(name, "<f8") for name in VALUES]
    array = np.zeros(records, dtype=dtype)
    array["cycle"] = np.arange(records)
    array["time_s"] = array["cycle"] / 1000.0
    noise = np.random.default_rng(seed)
    for robot, lead in (("s", 0.0), ("m", 0.01)):
        t = array["time_s"] + lead
        for joint in (1, 2, 3):
            phase = 0.6 * condition + joint
            w = 2 * np.pi * (0.5 + 0.2 * joint)
            amplitude = 0.1 * joint
            array[f"theta_{robot}{joint}"] = amplitude * np.sin(w * t + phase)
            array[f"dtheta_{robot}{joint}"] = amplitude * w * np.cos(w * t + phase)
            sign = 1.0 if robot == "s" else -1.0
            array[f"tau_{robot}{joint}"] = sign * 0.02 * np.sin(w * t + phase + 1.0)
            array[f"tau_{robot}{joint}"] += 1e-4 * noise.standard_normal(records)
    return array


def write_dataset(folder: Path, conditions: int = 2, trials_per_condition: int = 3, seconds: float = 1.2,
                  task: str = "drawing", edit: Callable[[int, np.ndarray], np.ndarray] | None = None) -> Path:
    """Writes the folder and returns it; `edit(trial, records)` may change a trial's records
    (to make a bad dataset) before it is saved."""
    folder.mkdir(parents=True, exist_ok=True)
    entries = []
    for trial in range(conditions * trials_per_condition):
        condition = trial % conditions
        name = f"trial-{trial:03d}"
        records = trial_records(condition, seconds, seed=trial)
        if edit is not None:
            records = edit(trial, records)
        (folder / name).mkdir(parents=True, exist_ok=True)
        np.save(folder / name / "samples.npy", records)
        entries.append({"trial": name, "condition": f"phase={condition}", "seed": trial, "success": True})
    index = {"task": task, "trials_planned": len(entries), "trials_done": len(entries), "trials": entries}
    (folder / "index.json").write_text(json.dumps(index, indent=2))
    return folder
