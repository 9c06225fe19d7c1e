"""LeRobot v3.0 export read back with pyarrow/pandas against LeRobot's documented layout."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from synthetic import ACTION, COMMAND, OBSERVATION, samples, schema

from bilateral_export.stats import STAT_KEYS

DEFAULTS = ["timestamp", "frame_index", "episode_index", "index", "task_index"]


def load(out: Path) -> tuple[dict, pd.DataFrame, pd.DataFrame, pd.DataFrame, dict]:
    """info.json, the data, the episodes, the tasks and stats.json of an export."""
    info = json.loads((out / "meta/info.json").read_text())
    data = pq.read_table(out / "data/chunk-000/file-000.parquet").to_pandas()
    episodes = pq.read_table(out / "meta/episodes/chunk-000/file-000.parquet").to_pandas()
    tasks = pd.read_parquet(out / "meta/tasks.parquet")
    stats = json.loads((out / "meta/stats.json").read_text())
    return info, data, episodes, tasks, stats


def column(frame: pd.DataFrame, key: str) -> np.ndarray:
    """A vector column as an (n, k) array."""
    return np.stack(frame[key].to_numpy())


def expected(trial: int, fields: list[str], rows: int = 401, auto: bool = False) -> np.ndarray:
    """What the exporter read from the synthetic trial, as float32 like LeRobot stores it."""
    a = samples(trial, rows, auto)
    return np.stack([a[f] for f in fields], axis=1).astype(np.float32)


@pytest.fixture
def demo_out(tmp_path: Path, demo_set: Path, export) -> Path:
    out = tmp_path / "lerobot"
    status, stdout, stderr = export("lerobot", out, demo_set)
    assert status == 0, stderr
    assert "trial-001" in stderr and "lost" in stderr  # the lost trial is skipped, said so
    assert "wrote 2 episodes" in stdout
    return out


def test_info_json_has_lerobot_v30_keys_and_features(demo_out: Path) -> None:
    info, *_ = load(demo_out)
    assert info["codebase_version"] == "v3.0"
    assert info["fps"] == 1000
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (2, 802, 2)
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["video_path"] is None
    assert info["splits"] == {"train": "0:2"}
    assert (info["chunks_size"], info["data_files_size_in_mb"]) == (1000, 100)
    features = info["features"]
    state, action = features["observation.state"], features["action"]
    assert (state["dtype"], state["shape"], state["names"]) == ("float32", [9], OBSERVATION)
    assert (action["dtype"], action["shape"], action["names"]) == ("float32", [9], ACTION)
    assert state["info"]["units"] == ["rad"] * 3 + ["rad/s"] * 3 + ["N·m"] * 3
    assert state["info"]["role"] == "observation" and action["info"]["role"] == "action"
    for key in DEFAULTS:
        assert features[key]["shape"] == [1]
    assert list(features)[-5:] == DEFAULTS  # LeRobot appends its columns after ours
    # Extras stay out of observation.* so LeRobot policies do not take them as inputs.
    assert {"motor", "ground_truth", "condition", "command", "status.mode"} <= set(features)
    assert not [k for k in features if k.startswith("observation.") and k != "observation.state"]
    assert "prediction" not in features  # NaN throughout teleoperation: left out


def test_frames_round_trip_per_episode(demo_out: Path) -> None:
    _, data, episodes, tasks, _ = load(demo_out)
    assert list(episodes["length"]) == [401, 401]
    assert list(episodes["bilateral/trial"]) == ["trial-000", "trial-002"]
    task_of = {int(i): t for t, i in zip(tasks.index, tasks["task_index"], strict=True)}
    for k, trial in enumerate((0, 2)):
        ep = episodes.iloc[k]
        rows = data.iloc[ep["dataset_from_index"] : ep["dataset_to_index"]]
        assert (rows["episode_index"] == k).all()
        np.testing.assert_array_equal(rows["frame_index"], np.arange(401))
        np.testing.assert_array_equal(rows["index"], np.arange(401) + 401 * k)
        np.testing.assert_allclose(rows["timestamp"], np.arange(401) / 1000, atol=1e-6)
        np.testing.assert_array_equal(
            column(rows, "observation.state"), expected(trial, OBSERVATION)
        )
        np.testing.assert_array_equal(column(rows, "action"), expected(trial, ACTION))
        assert task_of[int(rows["task_index"].iloc[0])] == ep["tasks"][0]
    assert list(episodes["tasks"].map(list)) == [
        ["draw a line along the ruler (the ruler inclined 0°, reference line B)"],
        ["draw a line along the ruler (the ruler inclined 40°, reference line B)"],
    ]


def test_autonomous_set_at_50_hz_uses_the_command_as_action(
    tmp_path: Path, auto_set: Path, export
) -> None:
    out = tmp_path / "lerobot50"
    status, _, stderr = export("lerobot", out, auto_set, "--rate-hz", "50")
    assert status == 0, stderr
    info, data, episodes, _, _ = load(out)
    assert info["fps"] == 50
    assert list(episodes["length"]) == [21, 21]  # rows 0, 20, …, 400 of 401
    assert info["features"]["action"]["names"] == COMMAND
    assert info["features"]["master"]["names"] == ACTION  # the resting master, kept as an extra
    assert info["features"]["prediction"]["shape"] == [9]
    for k in range(2):
        rows = data[data["episode_index"] == k]
        every20 = np.arange(0, 401, 20)
        np.testing.assert_array_equal(
            column(rows, "observation.state"), expected(k, OBSERVATION, auto=True)[every20]
        )
        np.testing.assert_array_equal(
            column(rows, "action"), expected(k, COMMAND, auto=True)[every20]
        )
        np.testing.assert_allclose(rows["timestamp"], np.arange(21) / 50, atol=1e-6)


def test_fps_option_is_the_same_as_rate_hz(tmp_path: Path, demo_set: Path, export) -> None:
    status, _, stderr = export("lerobot", tmp_path / "o", demo_set, "--fps", "100")
    assert status == 0, stderr
    assert json.loads((tmp_path / "o/meta/info.json").read_text())["fps"] == 100


def test_stats_global_and_per_episode(demo_out: Path) -> None:
    info, data, episodes, _, stats = load(demo_out)
    assert set(stats) == set(info["features"])
    state = column(data, "observation.state").astype(np.float64)
    s = stats["observation.state"]
    assert set(s) == set(STAT_KEYS)
    assert s["count"] == [802]
    np.testing.assert_allclose(s["mean"], state.mean(axis=0), rtol=1e-9)
    np.testing.assert_allclose(s["std"], state.std(axis=0), rtol=1e-9)
    np.testing.assert_allclose(s["min"], state.min(axis=0))
    np.testing.assert_allclose(s["q50"], np.quantile(state, 0.5, axis=0), rtol=1e-9)
    assert stats["frame_index"]["max"] == [400]
    first = state[:401]
    np.testing.assert_allclose(episodes["stats/observation.state/mean"][0], first.mean(axis=0))
    np.testing.assert_allclose(
        episodes["stats/observation.state/q99"][0], np.quantile(first, 0.99, axis=0)
    )
    assert list(episodes["stats/action/count"][1]) == [401]


def test_tasks_parquet_is_indexed_by_the_prompt(demo_out: Path) -> None:
    _, _, _, tasks, _ = load(demo_out)
    assert tasks.index.name == "task"
    assert list(tasks["task_index"]) == [0, 1]


def test_parquet_carries_the_datasets_feature_types(demo_out: Path) -> None:
    info, *_ = load(demo_out)
    meta = pq.read_schema(demo_out / "data/chunk-000/file-000.parquet").metadata
    hf = json.loads(meta[b"huggingface"])["info"]["features"]
    assert hf["observation.state"] == {
        "feature": {"dtype": "float32", "_type": "Value"},
        "length": 9,
        "_type": "List",
    }
    assert hf["timestamp"] == {"dtype": "float32", "_type": "Value"}
    assert set(hf) == set(info["features"])
    assert pq.ParquetFile(demo_out / "data/chunk-000/file-000.parquet").num_row_groups == 2


def test_schema_and_manifest_travel_in_meta(demo_out: Path) -> None:
    assert json.loads((demo_out / "meta/schema.json").read_text()) == schema()
    manifest = json.loads((demo_out / "meta/bilateral_export.json").read_text())
    assert manifest["format"] == "lerobot" and manifest["codebase_version"] == "v3.0"
    assert manifest["action_role"] == "action" and manifest["rate_hz"] == 1000
    assert [e["trial"] for e in manifest["episodes"]] == ["trial-000", "trial-002"]
    assert [e["frames"] for e in manifest["episodes"]] == [401, 401]
    assert "theta_pred1" in manifest["omitted_fields"]["fields"]
    assert manifest["sets"][0]["lost_trials_skipped"][0].startswith("trial-001")


def test_hardware_set_leaves_out_the_ground_truth(tmp_path: Path, export) -> None:
    from synthetic import make_set

    hw = make_set(tmp_path, "hw", trials=1, hardware=True)
    status, _, stderr = export("lerobot", tmp_path / "o", hw)
    assert status == 0, stderr
    features = json.loads((tmp_path / "o/meta/info.json").read_text())["features"]
    assert "ground_truth" not in features
    assert "ground_truth.marking" in features  # integer flags are 0, not NaN: kept


def test_force_replaces_a_previous_export(demo_out: Path, demo_set: Path, export) -> None:
    status, _, stderr = export("lerobot", demo_out, demo_set, "--rate-hz", "10", "--force")
    assert status == 0, stderr
    assert json.loads((demo_out / "meta/info.json").read_text())["fps"] == 10
    assert not list(demo_out.parent.glob(".lerobot.*"))  # no staging folder left behind
