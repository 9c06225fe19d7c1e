"""LeRobotDataset v3.0 writer (``codebase_version`` "v3.0", LeRobot ≥ 0.4).

Layout, as LeRobot's own writer produces it (lerobot/datasets/utils.py, dataset_metadata.py
and compute_stats.py; checked by reading an export back with ``LeRobotDataset``)::

    meta/info.json                          fps, features (dtype, shape, names), totals, paths
    meta/stats.json                         per feature: min max mean std count q01 q10 q50 q90 q99
    meta/tasks.parquet                      task prompt (index "task") -> task_index
    meta/episodes/chunk-000/file-000.parquet  one row per episode: tasks, length, file and
                                            frame range, stats/<feature>/<stat>
    data/chunk-000/file-000.parquet         one row per frame, one row group per episode

Beside them, ``meta/schema.json`` (the set's schema) and ``meta/bilateral_export.json`` (the
manifest) make the units and roles travel with the dataset; each feature's ``info`` in
info.json names its role, source fields, units and meanings as well.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from .episodes import Episode, ExportPlan, Frames, iterate_frames
from .features import Feature
from .stats import STAT_KEYS, Stats, dataset_stats, feature_stats, to_json

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000
DATA_FILES_SIZE_IN_MB = 100
VIDEO_FILES_SIZE_IN_MB = 200
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
ROBOT_TYPE = "bilateral_3dof"
# The columns LeRobot adds to every dataset, after the user's features.
DEFAULT_FEATURES: dict[str, str] = {
    "timestamp": "float32",
    "frame_index": "int64",
    "episode_index": "int64",
    "index": "int64",
    "task_index": "int64",
}


def write_lerobot(plan: ExportPlan, out: Path) -> dict[str, Any]:
    """Writes the dataset into ``out``; returns what the manifest should say of the format."""
    features = _features_json(plan)
    writer = _DataWriter(out)
    episodes_rows: list[dict[str, Any]] = []
    per_key: dict[str, list[np.ndarray]] = {key: [] for key in features}
    tasks = plan.tasks
    lengths: list[int] = []
    for episode, frames in iterate_frames(plan):
        columns = _columns(plan, episode, frames, writer.total_frames, tasks.index(episode.task))
        chunk, file, start = writer.write(columns, features)
        for key, values in columns.items():
            per_key[key].append(values)
        episodes_rows.append(_episode_row(episode, columns, chunk, file, start))
        lengths.append(len(frames))
    writer.close()
    _write_json(
        out / "meta" / "stats.json", {k: to_json(dataset_stats(v)) for k, v in per_key.items()}
    )
    _write_tasks(out, tasks)
    _write_episodes(out, episodes_rows)
    _write_json(out / "meta" / "info.json", _info(plan, features, writer.total_frames))
    return {
        "format": "lerobot",
        "codebase_version": CODEBASE_VERSION,
        "fps": plan.rate_hz,
        "frames": lengths,
    }


def _feature_entry(feature: Feature, plan: ExportPlan) -> dict[str, Any]:
    """``{"dtype", "shape", "names", "info"}`` of one feature in info.json."""
    return {
        "dtype": "int64" if feature.integer else "float32",
        "shape": [len(feature.fields)],
        "names": feature.names,
        "info": feature.describe(plan.schema),
    }


def _features_json(plan: ExportPlan) -> dict[str, dict[str, Any]]:
    """info.json's ``features``: ours in plan order, then LeRobot's default columns."""
    features = {f.key: _feature_entry(f, plan) for f in plan.features.all()}
    for key, dtype in DEFAULT_FEATURES.items():
        features[key] = {"dtype": dtype, "shape": [1], "names": None}
    features["timestamp"]["info"] = {"unit": "s", "meaning": "time since the episode's first frame"}
    return features


def _columns(
    plan: ExportPlan, episode: Episode, frames: Frames, first_index: int, task_index: int
) -> dict[str, np.ndarray]:
    """An episode's values per feature, as stored (float32 / int64; scalars 1-D)."""
    n = len(frames)
    columns: dict[str, np.ndarray] = {}
    for feature in plan.features.all():
        values = feature.values(frames.rows)
        if not feature.integer:
            values = values.astype(np.float32)
            if values.shape[1] == 1:
                values = values[:, 0]
        columns[feature.key] = values
    columns["timestamp"] = frames.timestamp.astype(np.float32)
    columns["frame_index"] = np.arange(n, dtype=np.int64)
    columns["episode_index"] = np.full(n, episode.index, dtype=np.int64)
    columns["index"] = np.arange(first_index, first_index + n, dtype=np.int64)
    columns["task_index"] = np.full(n, task_index, dtype=np.int64)
    return columns


def _arrow_column(values: np.ndarray) -> pa.Array:
    """A 1-D array as a plain column, a 2-D one as a fixed-size list (``datasets`` List)."""
    if values.ndim == 1:
        return pa.array(values)
    flat = pa.array(np.ascontiguousarray(values).reshape(-1))
    return pa.FixedSizeListArray.from_arrays(flat, values.shape[1])


def _hf_feature(entry: dict[str, Any]) -> dict[str, Any]:
    """The Hugging Face ``datasets`` type of a feature, as LeRobot maps it."""
    value = {"dtype": entry["dtype"], "_type": "Value"}
    if entry["shape"] == [1]:
        return value
    return {"feature": value, "length": entry["shape"][0], "_type": "List"}


def _hf_metadata(features: dict[str, dict[str, Any]]) -> dict[bytes, bytes]:
    """The parquet schema metadata ``datasets`` writes, so it reads the columns' types."""
    info = {"info": {"features": {k: _hf_feature(v) for k, v in features.items()}}}
    return {b"huggingface": json.dumps(info).encode()}


@dataclass
class _DataWriter:
    """Appends episodes to data/chunk-*/file-*.parquet, a new file past LeRobot's size limit."""

    root: Path
    chunk: int = 0
    file: int = 0
    file_bytes: int = 0
    total_frames: int = 0
    writer: pq.ParquetWriter | None = field(default=None)

    def write(
        self, columns: dict[str, np.ndarray], features: dict[str, Any]
    ) -> tuple[int, int, int]:
        """Writes one episode as one row group; returns its chunk, file and first index."""
        table = pa.table({k: _arrow_column(v) for k, v in columns.items()})
        table = table.replace_schema_metadata(_hf_metadata(features))
        if (
            self.writer is not None
            and self.file_bytes + table.nbytes > DATA_FILES_SIZE_IN_MB * 2**20
        ):
            self._next_file()
        if self.writer is None:
            path = self.root / DATA_PATH.format(chunk_index=self.chunk, file_index=self.file)
            path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = pq.ParquetWriter(path, table.schema, compression="snappy")
        self.writer.write_table(table)
        self.file_bytes += table.nbytes
        start = self.total_frames
        self.total_frames += table.num_rows
        return self.chunk, self.file, start

    def _next_file(self) -> None:
        """Closes the current file and moves to the next (a new chunk every CHUNKS_SIZE files)."""
        self.close()
        self.file_bytes = 0
        self.file += 1
        if self.file == CHUNKS_SIZE:
            self.chunk, self.file = self.chunk + 1, 0

    def close(self) -> None:
        """Finishes the open file (its footer), if any."""
        if self.writer is not None:
            self.writer.close()
            self.writer = None


def _episode_row(
    episode: Episode, columns: dict[str, np.ndarray], chunk: int, file: int, start: int
) -> dict[str, Any]:
    """One row of the episodes parquet, in LeRobot's column order, plus our provenance."""
    n = len(columns["frame_index"])
    row: dict[str, Any] = {
        "episode_index": episode.index,
        "tasks": [episode.task],
        "length": n,
        "data/chunk_index": chunk,
        "data/file_index": file,
        "dataset_from_index": start,
        "dataset_to_index": start + n,
    }
    for key, values in columns.items():
        stats: Stats = feature_stats(values)
        for stat in STAT_KEYS:
            row[f"stats/{key}/{stat}"] = stats[stat].tolist()
    row["meta/episodes/chunk_index"] = 0
    row["meta/episodes/file_index"] = 0
    row["bilateral/set"] = str(episode.trial_set.path)
    row["bilateral/trial"] = episode.trial.name
    row["bilateral/condition"] = episode.trial.condition
    row["bilateral/seed"] = episode.trial.seed
    row["bilateral/success"] = episode.trial.success
    return row


def _write_episodes(out: Path, rows: list[dict[str, Any]]) -> None:
    """meta/episodes/chunk-000/file-000.parquet (one file: a few rows per episode)."""
    columns = {key: [row[key] for row in rows] for key in rows[0]}
    table = pa.table({k: _episode_column(k, v) for k, v in columns.items()})
    path = out / EPISODES_PATH.format(chunk_index=0, file_index=0)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path, compression="snappy")


def _episode_column(key: str, values: list[Any]) -> pa.Array:
    """Explicit types where inference could guess wrong (a seed column of nulls)."""
    if key == "bilateral/seed":
        return pa.array(values, type=pa.int64())
    return pa.array(values)


def _write_tasks(out: Path, tasks: list[str]) -> None:
    """meta/tasks.parquet: a pandas frame indexed by the prompt, as LeRobot writes it."""
    frame = pd.DataFrame({"task_index": range(len(tasks))}, index=pd.Index(tasks, name="task"))
    frame["task_index"] = frame["task_index"].astype("int64")
    path = out / "meta" / "tasks.parquet"
    path.parent.mkdir(parents=True, exist_ok=True)
    frame.to_parquet(path)


def _info(plan: ExportPlan, features: dict[str, Any], total_frames: int) -> dict[str, Any]:
    """meta/info.json, key for key as LeRobot v3.0 writes it (no videos)."""
    return {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": ROBOT_TYPE,
        "total_episodes": len(plan.episodes),
        "total_frames": total_frames,
        "total_tasks": len(plan.tasks),
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": DATA_FILES_SIZE_IN_MB,
        "video_files_size_in_mb": VIDEO_FILES_SIZE_IN_MB,
        "fps": plan.rate_hz,
        "splits": {"train": f"0:{len(plan.episodes)}"},
        "data_path": DATA_PATH,
        "video_path": None,
        "features": features,
    }


def _write_json(path: Path, data: Any) -> None:
    """Indented JSON, as LeRobot writes its metadata."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=4, ensure_ascii=False) + "\n", encoding="utf-8")
