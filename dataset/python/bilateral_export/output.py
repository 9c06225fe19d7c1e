"""The output folder: refusing to clobber, staging, the sidecar files, and the final rename.

An export is written into a hidden sibling folder and renamed onto OUT_DIR only when complete,
so a failed or interrupted export never leaves a half-written dataset that a loader would take
for whole. ``--force`` replaces only a folder that holds a previous export (its manifest), so
a typo in OUT_DIR cannot delete unrelated files.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .episodes import ExportPlan
from .errors import ExportError

MANIFEST = "bilateral_export.json"
SCHEMA_COPY = "schema.json"


def check_out(out: Path, force: bool, set_dirs: Sequence[Path]) -> None:
    """Refuses an OUT_DIR that is a file, inside or around a set, or an occupied folder."""
    if out.exists() and not out.is_dir():
        raise ExportError(f"{out}: exists and is not a folder")
    target = out.resolve()
    for s in set_dirs:
        source = s.resolve()
        if target == source or source in target.parents or target in source.parents:
            raise ExportError(f"{out}: overlaps the set {s}; choose an --out outside every set")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise ExportError(f"{out}: exists and is not empty; pass --force to replace it")
        if not _is_previous_export(out):
            raise ExportError(
                f"{out}: not empty and holds no {MANIFEST} of a previous export; --force "
                f"replaces only an earlier export, so remove or rename this folder yourself"
            )


def _is_previous_export(out: Path) -> bool:
    """Whether the folder is one this exporter wrote (its manifest at the top or in meta/)."""
    return (out / MANIFEST).is_file() or (out / "meta" / MANIFEST).is_file()


def staging_dir(out: Path) -> Path:
    """A fresh hidden folder beside OUT_DIR to write into (same file system: rename works)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = out.parent / f".{out.name}.partial-{os.getpid()}"
    if staging.exists():
        shutil.rmtree(staging)
    staging.mkdir()
    return staging


def publish(staging: Path, out: Path) -> None:
    """Moves the finished export onto OUT_DIR, replacing the previous one if any."""
    old = out.parent / f".{out.name}.old-{os.getpid()}"
    if out.exists():
        out.rename(old)
    staging.rename(out)
    if old.exists():
        shutil.rmtree(old)


def discard(staging: Path) -> None:
    """Removes an unfinished export."""
    shutil.rmtree(staging, ignore_errors=True)


def write_sidecars(folder: Path, plan: ExportPlan, written: dict[str, Any]) -> None:
    """The set's schema and the export's manifest (what came from where, at which rate)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / SCHEMA_COPY).write_text(
        json.dumps(plan.schema.raw, indent=2, ensure_ascii=False) + "\n", encoding="utf-8"
    )
    (folder / MANIFEST).write_text(
        json.dumps(manifest(plan, written), indent=2, ensure_ascii=False) + "\n", encoding="utf-8"
    )


def manifest(plan: ExportPlan, written: dict[str, Any]) -> dict[str, Any]:
    """Format, rate, roles, features and the episode ↔ trial mapping of an export."""
    frames = written.get("frames", [])
    return {
        "exporter": "bilateral_export",
        **{k: v for k, v in written.items() if k != "frames"},
        "schema": plan.schema.version,
        "schema_file": SCHEMA_COPY,
        "control_rate_hz": plan.schema.control_rate_hz,
        "rate_hz": plan.rate_hz,
        "stride": plan.stride,
        "autonomous": plan.autonomous,
        "action_role": plan.features.action.role,
        "roles": plan.schema.roles,
        "features": {f.key: f.describe(plan.schema) for f in plan.features.all()},
        "omitted_fields": {
            "fields": list(plan.features.omitted),
            "why": "NaN in every exported row (nothing recorded: e.g. the model prediction in "
            "teleoperation, the ground truth with a hardware driver, a condition the task lacks)",
        },
        "sets": [
            {
                "path": str(s.path),
                "task": s.task,
                "model": s.model,
                "clock": s.clock,
                "lost_trials_skipped": list(s.lost),
            }
            for s in plan.sets
        ],
        "episodes": [
            {
                "episode_index": e.index,
                "set": str(e.trial_set.path),
                "trial": e.trial.name,
                "condition": e.trial.condition,
                "seed": e.trial.seed,
                "success": e.trial.success,
                "task": e.task,
                "frames": frames[e.index] if e.index < len(frames) else None,
            }
            for e in plan.episodes
        ],
    }
