"""Which ``samples.npy`` fields become which exported feature, decided from the schema roles.

Every format shares this plan so the three exports agree:

* ``observation.state`` — the ``observation`` role (the slave's θ, θ̇, τ): a policy's input;
* ``action`` — the ``action`` role (the master's response) in demonstrations, the ``command``
  role (what the slave was commanded) in autonomous runs;
* every other role (bar ``index`` and ``time``, which become the frame index and timestamp) is
  carried as an extra: its float fields as one vector named after the role (``action`` as
  ``master`` when it is not the action), each integer field as a scalar ``<role>.<field>``.
  Extra float fields that are NaN in every exported row (the prediction in teleoperation, the
  ground truth with a hardware driver, a condition the task lacks) carry nothing and are left
  out; the export's manifest lists them.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import ExportError
from .schema import ACTION, COMMAND, INDEX, OBSERVATION, TIME, Field, Schema

STATE_KEY = "observation.state"
ACTION_KEY = "action"
MASTER_KEY = "master"


@dataclass(frozen=True)
class Feature:
    """One exported feature: a key and the schema fields it is made of, in schema order."""

    key: str
    role: str
    fields: tuple[Field, ...]

    @property
    def integer(self) -> bool:
        """Integer features are single fields exported as int64 scalars."""
        return not self.fields[0].is_float

    @property
    def names(self) -> list[str]:
        """The source field names, one per exported value."""
        return [f.name for f in self.fields]

    def values(self, rows: np.ndarray) -> np.ndarray:
        """``(n, k)`` float64 for a vector feature, ``(n,)`` int64 for an integer one."""
        if self.integer:
            return np.asarray(rows[self.fields[0].name]).astype(np.int64)
        return np.stack([np.asarray(rows[f.name], dtype=np.float64) for f in self.fields], axis=1)

    def describe(self, schema: Schema) -> dict[str, Any]:
        """Role, units and meanings of each value, so no reader needs the project's README."""
        return {
            "role": self.role,
            "role_meaning": schema.roles.get(self.role, ""),
            "fields": self.names,
            "units": [f.unit for f in self.fields],
            "descriptions": [f.description for f in self.fields],
        }


@dataclass(frozen=True)
class FeaturePlan:
    """The state, the action and the extras of an export, plus what was left out and why."""

    state: Feature
    action: Feature
    extras: tuple[Feature, ...]
    omitted: tuple[str, ...]

    def all(self) -> tuple[Feature, ...]:
        """Every exported feature, state and action first."""
        return (self.state, self.action, *self.extras)


def action_role(autonomous: bool) -> str:
    """The role that is the learned action: the master in teleoperation, else the command."""
    return COMMAND if autonomous else ACTION


def plan_features(
    schema: Schema, autonomous: bool, exported_rows: Iterable[np.ndarray]
) -> FeaturePlan:
    """The feature plan for sets of one schema; ``exported_rows`` decides what is all NaN."""
    source = action_role(autonomous)
    state = _vector(schema, OBSERVATION, STATE_KEY, "the slave's response")
    action = _vector(schema, source, ACTION_KEY, _action_meaning(autonomous))
    candidates = _extra_features(schema, source)
    carried = _fields_with_data(candidates, exported_rows)
    extras: list[Feature] = []
    omitted: list[str] = []
    for feature in candidates:
        if feature.integer:
            extras.append(feature)
            continue
        kept = tuple(f for f in feature.fields if f.name in carried)
        omitted.extend(f.name for f in feature.fields if f.name not in carried)
        if kept:
            extras.append(Feature(feature.key, feature.role, kept))
    return FeaturePlan(state, action, tuple(extras), tuple(omitted))


def _action_meaning(autonomous: bool) -> str:
    """Why a role is needed, for the error when the schema lacks it."""
    if autonomous:
        return "the slave command (the action of an autonomous run; index.json has 'model')"
    return "the master's response (the action of a demonstration)"


def _vector(schema: Schema, role: str, key: str, meaning: str) -> Feature:
    """A required all-float feature made of every field of ``role``."""
    fields = schema.of_role(role)
    if not fields:
        raise ExportError(f"{schema.path}: no samples.npy field has role '{role}' ({meaning})")
    ints = [f.name for f in fields if not f.is_float]
    if ints:
        raise ExportError(
            f"{schema.path}: role '{role}' must be all floats, but {', '.join(ints)} are integers"
        )
    return Feature(key, role, fields)


def _extra_key(role: str, source: str) -> str:
    """An extra's key: its role, with the master's response renamed when it is not the action."""
    if role == ACTION and source != ACTION:
        return MASTER_KEY
    return role


def _extra_features(schema: Schema, source: str) -> list[Feature]:
    """Every role but index, time, observation and the action, in schema order."""
    extras: list[Feature] = []
    for role in schema.roles_in_order():
        if role in (INDEX, TIME, OBSERVATION, source):
            continue
        key = _extra_key(role, source)
        fields = schema.of_role(role)
        floats = tuple(f for f in fields if f.is_float)
        if floats:
            extras.append(Feature(key, role, floats))
        extras.extend(Feature(f"{key}.{f.name}", role, (f,)) for f in fields if not f.is_float)
    return extras


def _fields_with_data(candidates: list[Feature], exported_rows: Iterable[np.ndarray]) -> set[str]:
    """Names of the candidate float fields that hold a finite value in some exported row."""
    pending = {f.name for c in candidates if not c.integer for f in c.fields}
    found: set[str] = set()
    for rows in exported_rows:
        for name in list(pending):
            if np.isfinite(np.asarray(rows[name])).any():
                found.add(name)
                pending.discard(name)
        if not pending:
            break
    return found
