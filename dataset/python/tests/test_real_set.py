"""A real 2-trial set recorded by ``target/release/bilateral teleop``, exported three ways.

Runs where the binary is built and writes ``schema.json`` (the Rust side's
``bilateral.dataset/2``); skipped, saying which, where either is absent. Recording takes a
few seconds in lockstep.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import h5py
import numpy as np
import pyarrow.parquet as pq
import pytest

BINARY = Path(__file__).resolve().parents[3] / "target" / "release" / "bilateral"


@pytest.fixture(scope="module")
def real_set(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if not BINARY.is_file():
        pytest.skip(f"{BINARY} is not built (cargo build --release)")
    out = tmp_path_factory.mktemp("real") / "set"
    cmd = [
        str(BINARY),
        "teleop",
        "--task",
        "drawing",
        "--trials",
        "2",
        "--seed",
        "1",
        "--out",
        str(out),
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    if not (out / "schema.json").is_file():
        pytest.skip(f"{BINARY} does not write schema.json yet (built before the Rust side landed)")
    return out


def by_role(schema: dict, role: str) -> list[str]:
    return [f["name"] for f in schema["files"]["samples.npy"]["fields"] if f["role"] == role]


def test_real_set_exports_and_round_trips(real_set: Path, tmp_path: Path, export) -> None:
    schema = json.loads((real_set / "schema.json").read_text())
    slave, master = by_role(schema, "observation"), by_role(schema, "action")
    trials = [np.load(real_set / f"trial-{i:03d}" / "samples.npy") for i in range(2)]
    for fmt in ("lerobot", "robomimic", "act"):
        status, _, stderr = export(fmt, tmp_path / fmt, real_set, "--rate-hz", "50")
        assert status == 0, stderr
    data = pq.read_table(tmp_path / "lerobot/data/chunk-000/file-000.parquet").to_pandas()
    info = json.loads((tmp_path / "lerobot/meta/info.json").read_text())
    assert info["fps"] == 50 and info["total_episodes"] == 2
    assert info["features"]["observation.state"]["names"] == slave
    for k, a in enumerate(trials):
        rows = a[::20]
        want_s = np.stack([rows[f] for f in slave], axis=1)
        want_m = np.stack([rows[f] for f in master], axis=1)
        ep = data[data["episode_index"] == k]
        assert len(ep) == len(rows)
        np.testing.assert_array_equal(
            np.stack(ep["observation.state"].to_numpy()), want_s.astype(np.float32)
        )
        np.testing.assert_array_equal(np.stack(ep["action"].to_numpy()), want_m.astype(np.float32))
        with h5py.File(tmp_path / "robomimic/dataset.hdf5", "r") as f:
            np.testing.assert_array_equal(f[f"data/demo_{k}/obs/state"][()], want_s)
            np.testing.assert_array_equal(f[f"data/demo_{k}/actions"][()], want_m)
        with h5py.File(tmp_path / f"act/episode_{k}.hdf5", "r") as root:
            assert bool(root.attrs["sim"]) is True
            np.testing.assert_array_equal(root["/action"][()], want_m.astype(np.float32))


MODEL = BINARY.parents[2] / "onnx" / "models" / "drawing-sm2sm-ar.onnx"


def test_real_autonomous_run_exports_the_models_command(tmp_path: Path) -> None:
    """`bilateral run` then `bilateral export` (the Rust wrapper, as a user runs it): the
    action of an autonomous episode is the command the controller applied, not the idle
    master, and the model's predictions travel as an extra feature."""
    if not BINARY.is_file():
        pytest.skip(f"{BINARY} is not built (cargo build --release)")
    runs = tmp_path / "runs"
    record = [str(BINARY), "run", "--model", str(MODEL), "--task", "drawing", "--trials", "1"]
    done = subprocess.run(
        [*record, "--duration-s", "1", "--out", str(runs)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    out = tmp_path / "lerobot"
    done = subprocess.run(
        [str(BINARY), "export", "--format", "lerobot", "--out", str(out), str(runs)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "action = command" in done.stdout, done.stdout
    schema = json.loads((runs / "schema.json").read_text())
    command = by_role(schema, "command")
    a = np.load(runs / "trial-000" / "samples.npy")
    data = pq.read_table(out / "data/chunk-000/file-000.parquet").to_pandas()
    want = np.stack([a[f] for f in command], axis=1).astype(np.float32)
    np.testing.assert_array_equal(np.stack(data["action"].to_numpy()), want)
    master = np.stack([a[f] for f in by_role(schema, "action")], axis=1)
    assert np.abs(want[:, 1] - master[:, 1]).max() > 0.01, "the action is not the idle master"
    info = json.loads((out / "meta/info.json").read_text())
    assert info["features"]["action"]["names"] == command
    assert any("pred" in str(v.get("names")) for v in info["features"].values()), info["features"]
