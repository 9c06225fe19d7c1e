"""The export plan: which trials become which episodes, at which rate, with which features.

One episode per finished trial, numbered through the sets in the order given. The sets of one
export must share a schema layout and be all demonstrations or all autonomous runs, because
``action`` means the master's response in one and the slave command in the other.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ExportError
from .features import FeaturePlan, plan_features
from .schema import INDEX, TIME, Schema
from .tasks import task_text
from .trialset import Trial, TrialSet, load_samples, load_set

# LeRobot's default tolerance between a frame's timestamp and frame_index / fps.
TIMESTAMP_TOLERANCE_S = 1e-4


@dataclass(frozen=True)
class Episode:
    """One exported episode: a trial of a set and its task prompt."""

    index: int
    trial_set: TrialSet
    trial: Trial
    task: str


@dataclass(frozen=True)
class Frames:
    """An episode's exported rows (every ``stride``-th record) and their timing."""

    rows: np.ndarray
    timestamp: np.ndarray
    cycle: np.ndarray

    def __len__(self) -> int:
        return len(self.rows)


@dataclass(frozen=True)
class ExportPlan:
    """Everything a writer needs: the episodes, the rate and the feature plan."""

    sets: tuple[TrialSet, ...]
    schema: Schema
    autonomous: bool
    rate_hz: int
    stride: int
    episodes: tuple[Episode, ...]
    features: FeaturePlan

    @property
    def tasks(self) -> list[str]:
        """The distinct task prompts in order of first use (task_index order)."""
        seen: list[str] = []
        for e in self.episodes:
            if e.task not in seen:
                seen.append(e.task)
        return seen

    def frames(self, episode: Episode) -> Frames:
        """Loads an episode's exported rows (a copy: the file is closed afterwards)."""
        return exported_frames(episode.trial, self.schema, self.stride, self.rate_hz)

    def notes(self) -> list[str]:
        """What the user should know that is not an error: the lost trials skipped."""
        return [
            f"{s.path / 'index.json'}: trial {lost} was lost (no folder); skipped"
            for s in self.sets
            for lost in s.lost
        ]


def stride_for(rate_hz: int | None, control_rate_hz: int) -> tuple[int, int]:
    """``(rate, stride)``: the export rate must divide the control rate (whole rows only)."""
    if rate_hz is None:
        return control_rate_hz, 1
    if rate_hz <= 0 or control_rate_hz % rate_hz != 0:
        divisors = [d for d in range(1, control_rate_hz + 1) if control_rate_hz % d == 0]
        examples = ", ".join(str(d) for d in divisors[-6:])
        raise ExportError(
            f"--rate-hz {rate_hz}: must divide the control rate {control_rate_hz} Hz so every "
            f"frame is a recorded row (e.g. {examples})"
        )
    return rate_hz, control_rate_hz // rate_hz


def build_plan(
    set_dirs: Sequence[Path], rate_hz: int | None, fallback_schema: Path | None = None
) -> ExportPlan:
    """Reads and checks every set, then decides the episodes, rate and features."""
    sets = _load_sets(set_dirs, fallback_schema)
    schema = sets[0].schema
    autonomous = sets[0].autonomous
    rate, stride = stride_for(rate_hz, schema.control_rate_hz)
    episodes = tuple(
        Episode(i, s, t, task_text(s.task, t.condition))
        for i, (s, t) in enumerate((s, t) for s in sets for t in s.trials)
    )
    if not episodes:
        raise ExportError(
            f"nothing to export: {', '.join(str(s.path) for s in sets)} hold no finished trial"
        )
    rows = (exported_frames(e.trial, schema, stride, rate).rows for e in episodes)
    features = plan_features(schema, autonomous, rows)
    return ExportPlan(tuple(sets), schema, autonomous, rate, stride, episodes, features)


def _load_sets(set_dirs: Sequence[Path], fallback_schema: Path | None) -> list[TrialSet]:
    """Loads the sets and checks they can share one export."""
    if not set_dirs:
        raise ExportError("no SET_DIR given")
    resolved = [d.resolve() for d in set_dirs]
    for i, d in enumerate(resolved):
        if d in resolved[:i]:
            raise ExportError(f"{set_dirs[i]}: given twice")
    sets = [load_set(d, fallback_schema) for d in set_dirs]
    first = sets[0]
    for s in sets[1:]:
        if not s.schema.same_layout(first.schema):
            raise ExportError(
                f"{s.schema.path}: its fields or rate differ from {first.schema.path}; "
                f"export these sets separately"
            )
        if s.autonomous != first.autonomous:
            auto, demo = (s, first) if s.autonomous else (first, s)
            raise ExportError(
                f"{auto.path} holds autonomous runs (index.json has 'model') but {demo.path} "
                f"holds demonstrations: 'action' would mean the slave command in one and the "
                f"master's response in the other; export them separately"
            )
    return sets


def exported_frames(trial: Trial, schema: Schema, stride: int, rate_hz: int) -> Frames:
    """Every ``stride``-th row of a trial from its first, with timestamps checked against fps."""
    samples = load_samples(trial, schema)
    rows = np.array(samples[::stride])
    time = rows[schema.one_of_role(TIME).name].astype(np.float64)
    timestamp = time - time[0]
    expected = np.arange(len(rows)) / rate_hz
    off = np.flatnonzero(np.abs(timestamp - expected) > TIMESTAMP_TOLERANCE_S)
    if off.size:
        k = int(off[0])
        raise ExportError(
            f"{trial.samples_path}: exported row {k} is at {timestamp[k]:.6f} s, not "
            f"{expected[k]:.6f} s: the time field does not match {schema.control_rate_hz} Hz "
            f"in {schema.path}"
        )
    cycle = rows[schema.one_of_role(INDEX).name].astype(np.int64)
    return Frames(rows=rows, timestamp=timestamp, cycle=cycle)


def iterate_frames(plan: ExportPlan) -> Iterator[tuple[Episode, Frames]]:
    """Each episode with its frames, one trial in memory at a time."""
    for episode in plan.episodes:
        yield episode, plan.frames(episode)
