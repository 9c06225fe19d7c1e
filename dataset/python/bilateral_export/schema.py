"""Reading and checking a set's ``schema.json`` (``bilateral.dataset/N``).

The exporter never hard-codes a column name: which fields are the slave's response, which the
master's, their units and meanings all come from this file, so a field appended on the Rust
side travels to every export without a change here. Only the role names are fixed.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ExportError

SCHEMA_FILE = "schema.json"
SCHEMA_PREFIX = "bilateral.dataset/"
SAMPLES_FILE = "samples.npy"

# Roles the exporter itself relies on; every other role is carried as an extra feature.
INDEX = "index"
TIME = "time"
OBSERVATION = "observation"
ACTION = "action"
COMMAND = "command"


@dataclass(frozen=True)
class Field:
    """One column of ``samples.npy`` as the schema describes it."""

    name: str
    dtype: np.dtype
    unit: str
    role: str
    description: str
    since_version: int = 1

    @property
    def is_float(self) -> bool:
        """Float columns are grouped into vectors; integer columns stay scalars."""
        return self.dtype.kind == "f"


@dataclass(frozen=True)
class Schema:
    """A parsed ``schema.json``: the rates, the role meanings and the sample fields."""

    path: Path
    version: str
    control_rate_hz: int
    model_rate_hz: float | None
    roles: dict[str, str]
    fields: tuple[Field, ...]
    raw: dict[str, Any]

    def of_role(self, role: str) -> tuple[Field, ...]:
        """The fields of ``role`` in file order (the order the schema lists them)."""
        return tuple(f for f in self.fields if f.role == role)

    def one_of_role(self, role: str) -> Field:
        """The single field of a role that must have exactly one (index, time)."""
        found = self.of_role(role)
        if len(found) != 1:
            raise ExportError(
                f"{self.path}: expected exactly one samples.npy field with role "
                f"'{role}', found {len(found)}"
            )
        return found[0]

    def roles_in_order(self) -> list[str]:
        """Roles in the order their first field appears, so outputs follow the file."""
        seen: list[str] = []
        for f in self.fields:
            if f.role not in seen:
                seen.append(f.role)
        return seen

    def matching(self, names: tuple[str, ...]) -> Schema:
        """The schema of files that lack fields appended after the first layout version.

        A recording made before a field was appended (``since_version`` > 1) simply does not
        have it, as the Rust reader accepts; any other missing field is still an error when
        the samples are checked.
        """
        present = set(names)
        kept = tuple(f for f in self.fields if f.name in present or f.since_version == 1)
        return replace(self, fields=kept)

    def same_layout(self, other: Schema) -> bool:
        """Whether two sets can share one export (same fields, roles, units and rate)."""

        def layout(s: Schema) -> list[tuple[str, np.dtype, str, str]]:
            return [(f.name, f.dtype, f.unit, f.role) for f in s.fields]

        return layout(self) == layout(other) and self.control_rate_hz == other.control_rate_hz


def load_schema(set_dir: Path, fallback: Path | None = None) -> Schema:
    """Reads and checks ``set_dir/schema.json`` (or ``fallback`` for a set recorded before
    sets carried one: ``bilateral export`` passes the schema of the binaries that read it);
    any defect is an ExportError naming the file."""
    path = set_dir / SCHEMA_FILE
    if not path.is_file():
        if fallback is None:
            raise ExportError(
                f"{path}: missing (the set was recorded before sets carried their schema); "
                f"export it with `bilateral export`, or pass --schema FILE"
            )
        path = fallback
    raw = read_json_object(path)
    version = _version(raw, path)
    rate = _control_rate(raw, path)
    roles = raw.get("roles")
    if not isinstance(roles, dict) or not all(isinstance(k, str) for k in roles):
        raise ExportError(f"{path}: 'roles' must be an object of role name -> meaning")
    fields = _sample_fields(raw, path, set(roles))
    schema = Schema(
        path=path,
        version=version,
        control_rate_hz=rate,
        model_rate_hz=_optional_number(raw, "model_rate_hz", path),
        roles={k: str(v) for k, v in roles.items()},
        fields=fields,
        raw=raw,
    )
    schema.one_of_role(INDEX)
    schema.one_of_role(TIME)
    return schema


def read_json_object(path: Path) -> dict[str, Any]:
    """Parses a JSON object (schema.json, index.json), reporting the line of a syntax error."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise ExportError(f"{path}: not valid JSON (line {e.lineno}: {e.msg})") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ExportError(f"{path}: cannot be read ({e})") from None
    if not isinstance(data, dict):
        raise ExportError(f"{path}: expected a JSON object at the top level")
    return data


def _version(raw: dict[str, Any], path: Path) -> str:
    """The ``schema`` tag, which must be ``bilateral.dataset/<integer>``."""
    tag = raw.get("schema")
    if not isinstance(tag, str) or not tag.startswith(SCHEMA_PREFIX):
        raise ExportError(f"{path}: 'schema' must be '{SCHEMA_PREFIX}N', found {tag!r}")
    if not tag[len(SCHEMA_PREFIX) :].isdigit():
        raise ExportError(f"{path}: 'schema' version must be an integer, found {tag!r}")
    return tag


def _control_rate(raw: dict[str, Any], path: Path) -> int:
    """The control rate, a positive whole number of Hz (rows per second)."""
    rate = raw.get("control_rate_hz")
    if not isinstance(rate, (int, float)) or isinstance(rate, bool) or rate <= 0:
        raise ExportError(f"{path}: 'control_rate_hz' must be a positive number, found {rate!r}")
    if float(rate) != int(rate):
        raise ExportError(f"{path}: 'control_rate_hz' must be a whole number of Hz, found {rate}")
    return int(rate)


def _optional_number(raw: dict[str, Any], key: str, path: Path) -> float | None:
    """An optional numeric key (the model rate is informative only)."""
    value = raw.get(key)
    if value is None:
        return None
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        raise ExportError(f"{path}: '{key}' must be a number, found {value!r}")
    return float(value)


def _sample_fields(raw: dict[str, Any], path: Path, roles: set[str]) -> tuple[Field, ...]:
    """The ``files['samples.npy'].fields`` list, each entry checked."""
    try:
        entries = raw["files"][SAMPLES_FILE]["fields"]
    except (KeyError, TypeError):
        raise ExportError(f"{path}: missing files.'{SAMPLES_FILE}'.fields") from None
    if not isinstance(entries, list) or not entries:
        raise ExportError(f"{path}: files.'{SAMPLES_FILE}'.fields must be a non-empty list")
    fields = tuple(_field(e, i, path, roles) for i, e in enumerate(entries))
    names = [f.name for f in fields]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ExportError(f"{path}: samples.npy fields listed twice: {', '.join(duplicates)}")
    return fields


def _field(entry: Any, i: int, path: Path, roles: set[str]) -> Field:
    """One field entry: name, dtype, unit, role (a declared role) and description."""
    where = f"{path}: files.'{SAMPLES_FILE}'.fields[{i}]"
    if not isinstance(entry, dict):
        raise ExportError(f"{where}: expected an object")
    for key in ("name", "dtype", "unit", "role"):
        if not isinstance(entry.get(key), str):
            raise ExportError(f"{where}: '{key}' must be a string")
    name = entry["name"]
    try:
        dtype = np.dtype(entry["dtype"])
    except TypeError:
        raise ExportError(f"{where} ({name}): unknown dtype {entry['dtype']!r}") from None
    if dtype.kind not in "fiub":
        raise ExportError(f"{where} ({name}): dtype {entry['dtype']!r} is not numeric")
    if entry["role"] not in roles:
        raise ExportError(f"{where} ({name}): role {entry['role']!r} is not one of 'roles'")
    since = entry.get("since_version", 1)
    if not isinstance(since, int) or isinstance(since, bool) or since < 1:
        raise ExportError(f"{where} ({name}): 'since_version' must be a positive integer")
    return Field(
        name=name,
        dtype=dtype,
        unit=entry["unit"],
        role=entry["role"],
        description=str(entry.get("description", "")).strip(),
        since_version=since,
    )
