"""What the two HDF5 layouts (robomimic, ACT) share: per-episode attributes and sim detection.

Both keep provenance and units as HDF5 attributes (JSON strings where structured), so a file
read on its own still says which set and trial it came from and what each column means.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from .episodes import Episode, ExportPlan, Frames

GROUND_TRUTH = "ground_truth"


def episode_attrs(episode: Episode, n: int) -> dict[str, Any]:
    """Provenance of one episode: set, trial, condition, seed, success, task prompt, length."""
    return {
        "bilateral_set": str(episode.trial_set.path),
        "bilateral_trial": episode.trial.name,
        "condition": episode.trial.condition,
        "seed": -1 if episode.trial.seed is None else episode.trial.seed,
        "success": episode.trial.success,
        "task": episode.task,
        "num_frames": n,
    }


def features_json(plan: ExportPlan, keys: dict[str, str]) -> str:
    """``{output key: {role, fields, units, descriptions}}`` as JSON, for a file attribute."""
    described = {keys.get(f.key, f.key): f.describe(plan.schema) for f in plan.features.all()}
    return json.dumps(described, ensure_ascii=False)


def simulated(plan: ExportPlan, frames: Frames) -> bool:
    """Recorded with the simulator: its ground-truth fields hold data (NaN with hardware)."""
    fields = [f for f in plan.schema.of_role(GROUND_TRUTH) if f.is_float]
    return any(np.isfinite(np.asarray(frames.rows[f.name])).any() for f in fields)


def set_attrs(target: Any, attrs: dict[str, Any]) -> None:
    """Writes attributes on an h5py object (strings, numbers and booleans only)."""
    for key, value in attrs.items():
        target.attrs[key] = value
