"""Sets recorded before sets carried schema.json, and before the command and prediction fields
were appended (``bilateral.dataset/1``): exported with the binaries' schema passed as
``--schema``, the appended fields simply absent."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
from synthetic import BASE_FIELDS, FIELDS, OBSERVATION, make_set, schema


def make_v1_set(root: Path) -> Path:
    """A demonstration set as the first layout wrote it: 49 fields, no schema.json."""
    set_dir = make_set(root, "old", trials=2)
    (set_dir / "schema.json").unlink()
    names = [f[0] for f in FIELDS[:BASE_FIELDS]]
    for trial in sorted(set_dir.glob("trial-*")):
        full = np.load(trial / "samples.npy")
        old = np.zeros(len(full), dtype=[(n, full.dtype[n]) for n in names])
        for n in names:
            old[n] = full[n]
        np.save(trial / "samples.npy", old)
    return set_dir


def test_an_old_set_without_a_schema_needs_one(tmp_path: Path, export) -> None:
    old = make_v1_set(tmp_path)
    status, _, err = export("lerobot", tmp_path / "out", old)
    assert status == 2
    assert "schema.json: missing" in err and "--schema" in err


def test_an_old_set_exports_with_the_binaries_schema(tmp_path: Path, export) -> None:
    old = make_v1_set(tmp_path)
    current = tmp_path / "schema.json"
    current.write_text(json.dumps(schema()))
    status, _, err = export("lerobot", tmp_path / "out", old, "--schema", current)
    assert status == 0, err
    data = pq.read_table(tmp_path / "out/data/chunk-000/file-000.parquet").to_pandas()
    first = np.load(old / "trial-000" / "samples.npy")
    state = np.stack(data[data["episode_index"] == 0]["observation.state"].to_numpy())
    np.testing.assert_allclose(state[:, 0], first[OBSERVATION[0]], rtol=1e-6)  # float32
    info = json.loads((tmp_path / "out/meta/info.json").read_text())
    assert not any("cmd" in str(v.get("names")) for v in info["features"].values())


def test_a_field_of_the_first_version_is_still_required(tmp_path: Path, export) -> None:
    old = make_v1_set(tmp_path)
    trial = old / "trial-001" / "samples.npy"
    a = np.load(trial)
    kept = [n for n in a.dtype.names if n != "theta_s2"]
    np.save(trial, a[kept].copy())
    current = tmp_path / "schema.json"
    current.write_text(json.dumps(schema()))
    status, _, err = export("lerobot", tmp_path / "out", old, "--schema", current)
    assert status == 2
    assert "trial-001/samples.npy" in err and "theta_s2" in err
