"""Bad demonstrations are refused with a message naming the file and the field."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.lib.recfunctions as rfn
import pytest

from bilateral_train.cli import main
from bilateral_train.dataset import MASTER_TORQUE_COLUMNS, DatasetError, downsample, load_dataset, smooth_master_torque
from synthetic import write_dataset


def test_split_and_downsampling(dataset: Path) -> None:
    loaded = load_dataset([dataset])
    assert loaded.task == "drawing"
    assert [t.name.split("/")[1] for t in loaded.validation] == ["trial-004", "trial-005"]  # last of each condition
    assert len(loaded.train) == 4
    sequences = downsample(loaded.train[0].values)
    assert len(sequences) == 20
    np.testing.assert_array_equal(sequences[7][1], loaded.train[0].values[27])
    assert [len(s) for s in sequences[:2]] == [61, 60]  # 1201 records: offset 0 gets the last one


def bad(tmp_path: Path, trial: int, edit) -> Path:
    return write_dataset(tmp_path / "bad", edit=lambda n, r: edit(r) if n == trial else r)


def test_missing_column_names_file_and_field(tmp_path: Path) -> None:
    folder = bad(tmp_path, 2, lambda r: rfn.drop_fields(r, "tau_m2", usemask=False))
    with pytest.raises(DatasetError, match=r"trial-002/samples\.npy: missing field\(s\) tau_m2"):
        load_dataset([folder])


def test_nan_names_file_field_and_record(tmp_path: Path) -> None:
    def poison(records: np.ndarray) -> np.ndarray:
        records["dtheta_s3"][17] = np.nan
        return records

    folder = bad(tmp_path, 1, poison)
    with pytest.raises(DatasetError, match=r"trial-001/samples\.npy: field 'dtheta_s3' is nan at record 17"):
        load_dataset([folder])


def test_cycle_gap_is_refused(tmp_path: Path) -> None:
    folder = bad(tmp_path, 0, lambda r: np.delete(r, slice(50, 53)))
    with pytest.raises(DatasetError, match=r"trial-000/samples\.npy: field 'cycle' jumps from 49 to 53"):
        load_dataset([folder])


def test_no_trials_names_the_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = write_dataset(tmp_path / "empty", conditions=0)
    assert main(["train", "--data", str(folder), "--kind", "s2s", "--training", "teacher-forcing",
                 "--epochs", "1", "--out", str(tmp_path / "m.onnx")]) == 2
    assert f"{folder.resolve()}: no trial-*/samples.npy found" in capsys.readouterr().err


def test_missing_index_and_unknown_task(tmp_path: Path) -> None:
    folder = write_dataset(tmp_path / "demo", task="juggling")
    with pytest.raises(DatasetError, match=r"index\.json: field 'task' is 'juggling'"):
        load_dataset([folder])
    (folder / "index.json").unlink()
    with pytest.raises(DatasetError, match=r"index\.json: missing"):
        load_dataset([folder])


def test_not_a_structured_array(tmp_path: Path) -> None:
    folder = bad(tmp_path, 0, lambda r: np.zeros((len(r), 18)))
    with pytest.raises(DatasetError, match=r"trial-000/samples\.npy: expected a 1-D structured array"):
        load_dataset([folder])


def test_where_keeps_the_matching_conditions_only(dataset: Path) -> None:
    loaded = load_dataset([dataset], where=("phase=1",))
    assert {t.condition for t in (*loaded.train, *loaded.validation)} == {"phase=1"}
    assert [t.name.split("/")[1] for t in loaded.validation] == ["trial-005"]
    assert len(loaded.train) == 2
    with pytest.raises(DatasetError, match="no trial has phase=7"):
        load_dataset([dataset], where=("phase=7",))
    with pytest.raises(DatasetError, match="expected one KEY=VALUE"):
        load_dataset([dataset], where=("phase",))


def test_the_docs_one_call_pandas_example_runs_in_this_venv(dataset: Path) -> None:
    # docs/demonstrations.md, "Dataset format": np.load, then pd.DataFrame, one call each.
    import pandas as pd
    path = next(dataset.glob("trial-*/samples.npy"))
    a = np.load(path)
    df = pd.DataFrame(a)
    assert df.shape == (len(a), len(a.dtype.names))
    assert list(df.columns) == list(a.dtype.names)


def test_smoothing_the_master_torques_removes_the_tremor_band_and_touches_nothing_else(
        dataset: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = load_dataset([dataset])
    plain = data.train[0].values
    # A 10 Hz "tremor" on the master torques of a trial, on top of its slow motion.
    t = np.arange(len(plain)) / 1000.0
    tremor = 0.01 * np.sin(2 * np.pi * 10 * t)
    noisy = plain.copy()
    noisy[:, list(MASTER_TORQUE_COLUMNS)] += tremor[:, None]
    from dataclasses import replace
    data = replace(data, train=(replace(data.train[0], values=noisy),) + data.train[1:])
    smoothed = smooth_master_torque(data, 0.04).train[0].values
    others = [c for c in range(18) if c not in MASTER_TORQUE_COLUMNS]
    np.testing.assert_array_equal(smoothed[:, others], noisy[:, others])
    inner = slice(100, -100)  # away from the padded ends
    # A Gaussian of σ = 40 ms passes 10 Hz by exp(−(2π·10·0.04)²/2) = 4 % and the synthetic
    # motion (at most 1.1 Hz, 0.02 N·m) by 96 % and more: at most 0.4 + 0.8 mN·m are left.
    left = smoothed[inner][:, list(MASTER_TORQUE_COLUMNS)] - plain[inner][:, list(MASTER_TORQUE_COLUMNS)]
    assert np.abs(left).max() < 1.5e-3
    assert smooth_master_torque(data, 0.0) is data
    assert main(["train", "--data", str(dataset), "--kind", "s2m", "--training", "teacher-forcing", "--epochs", "1",
                 "--master-torque-smoothing-s", "0.5",
                 "--out", "x.onnx"]) == 2
    assert "--master-torque-smoothing-s must be 0 … 0.1 s, got 0.5" in capsys.readouterr().err
