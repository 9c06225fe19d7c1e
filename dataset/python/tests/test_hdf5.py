"""robomimic and ACT exports read back with h5py: layout and values round-trip."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
from synthetic import ACTION, COMMAND, OBSERVATION, make_set, samples, schema


def fields(trial: int, names: list[str], auto: bool = False) -> np.ndarray:
    a = samples(trial, 401, auto)
    return np.stack([a[n] for n in names], axis=1)


def test_robomimic_layout_and_values(tmp_path: Path, demo_set: Path, export) -> None:
    out = tmp_path / "rm"
    status, _, stderr = export("robomimic", out, demo_set)
    assert status == 0, stderr
    with h5py.File(out / "dataset.hdf5", "r") as f:
        data = f["data"]
        assert data.attrs["total"] == 802
        env = json.loads(data.attrs["env_args"])
        assert env["env_name"] == "bilateral_drawing" and env["type"] is None
        assert env["env_kwargs"]["rate_hz"] == 1000 and env["env_kwargs"]["simulated"] is True
        assert sorted(data) == ["demo_0", "demo_1"]
        for k, trial in enumerate((0, 2)):
            demo = data[f"demo_{k}"]
            assert demo.attrs["num_samples"] == 401
            assert demo.attrs["bilateral_trial"] == f"trial-{trial:03d}"
            np.testing.assert_array_equal(demo["actions"][()], fields(trial, ACTION))
            np.testing.assert_array_equal(demo["obs/state"][()], fields(trial, OBSERVATION))
            np.testing.assert_array_equal(demo["next_obs/state"][:-1], demo["obs/state"][1:])
            np.testing.assert_array_equal(demo["next_obs/state"][-1], demo["obs/state"][-1])
            assert demo["obs/status.mode"].shape == (401, 1)
            assert demo["obs/condition"].shape == (401, 3)
            assert demo["dones"][-1] == 1 and demo["dones"][:-1].sum() == 0
            assert demo["rewards"][-1] == 1.0  # trials 0 and 2 succeeded
        masks = {k: [d.decode() for d in f["mask"][k][()]] for k in f["mask"]}
        assert masks["success"] == ["demo_0", "demo_1"]
        assert masks["inclination=0,line=B"] == ["demo_0"]
        described = json.loads(data.attrs["bilateral_features"])
        assert described["state"]["fields"] == OBSERVATION
        assert json.loads(data.attrs["bilateral_schema"]) == schema()
    assert json.loads((out / "schema.json").read_text()) == schema()
    assert json.loads((out / "bilateral_export.json").read_text())["format"] == "robomimic"


def test_act_layout_and_values(tmp_path: Path, demo_set: Path, export) -> None:
    out = tmp_path / "act"
    status, _, stderr = export("act", out, demo_set, "--rate-hz", "100")
    assert status == 0, stderr
    assert sorted(p.name for p in out.glob("*.hdf5")) == ["episode_0.hdf5", "episode_1.hdf5"]
    every10 = np.arange(0, 401, 10)
    for k, trial in enumerate((0, 2)):
        with h5py.File(out / f"episode_{k}.hdf5", "r") as root:
            assert bool(root.attrs["sim"]) is True
            assert root.attrs["fps"] == 100
            obs = fields(trial, OBSERVATION)[every10].astype(np.float32)
            np.testing.assert_array_equal(root["/observations/qpos"][()], obs[:, 0:3])
            np.testing.assert_array_equal(root["/observations/qvel"][()], obs[:, 3:6])
            np.testing.assert_array_equal(root["/observations/effort"][()], obs[:, 6:9])
            action = fields(trial, ACTION)[every10].astype(np.float32)
            np.testing.assert_array_equal(root["/action"][()], action)
            assert root["/action"].dtype == np.float32
            assert list(root["/observations/images"]) == []
            split = json.loads(root.attrs["observation_fields"])
            assert split["qpos"] == ["theta_s1", "theta_s2", "theta_s3"]
            assert root.attrs["bilateral_trial"] == f"trial-{trial:03d}"
    assert json.loads((out / "schema.json").read_text()) == schema()


def test_act_autonomous_and_hardware(tmp_path: Path, export) -> None:
    hw = make_set(tmp_path, "hw", trials=1, autonomous=True, hardware=True)
    status, _, stderr = export("act", tmp_path / "act", hw)
    assert status == 0, stderr
    with h5py.File(tmp_path / "act/episode_0.hdf5", "r") as root:
        assert bool(root.attrs["sim"]) is False  # ground truth NaN: a hardware driver
        expected = fields(0, COMMAND, auto=True).astype(np.float32)
        np.testing.assert_array_equal(root["/action"][()], expected)
        assert json.loads(root.attrs["action_fields"]) == COMMAND
