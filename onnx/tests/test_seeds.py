"""Picking a training seed: by the split score of each run's closed-loop pick (successes, then the
secondary measure, then the validation loss), never by the lowest offline loss, and only among
runs that differ in their seed alone."""

import json
from pathlib import Path

import pytest

from bilateral_train.cli import main
from bilateral_train.seeds import SeedPickError, pick_seed

RECIPE = {"kind": "sm2sm", "training": "autoregressive", "layers": 2, "units": 50, "window": 300,
          "lr": 1e-4, "epochs": 150, "select_split": "erasing-between"}


def _record(folder: Path, seed: int, successes: int, secondary: float, val_loss: float, **recipe) -> Path:
    stem = f"erasing-2layers-seed{seed}-sm2sm-ar"
    path = folder / f"{stem}.train.json"
    pick = {"epoch": 100 + seed, "val_loss": val_loss, "successes": successes, "trials": 12,
            "secondary": secondary}
    path.write_text(json.dumps({
        "model": f"{stem}.onnx", "task": "erasing",
        "recipe": {**RECIPE, "seed": seed, "init_from": f"/x/{stem}.pt", "data": ["/x"], **recipe},
        "epochs_used": 150, "stopped": "all 150 epochs", "best_epoch": 10, "best_val_loss": val_loss / 2,
        "wall_time_s": 300.0, "seconds_per_epoch": {"train": 1.0, "validation": 0.1}, "train_trials": ["a"],
        "selection": {"split": {"name": "erasing-between"}, "pick": pick, "snapshots": [pick]},
    }))
    (folder / f"{stem}.onnx").write_bytes(f"model of seed {seed}".encode())
    return path


def test_the_split_score_decides_not_the_offline_loss(tmp_path: Path) -> None:
    low_loss = _record(tmp_path, 1, 8, 0.90, 1e-3)
    succeeds = _record(tmp_path, 2, 12, 0.80, 5e-3)
    close = _record(tmp_path, 3, 12, 0.70, 2e-3)
    winner, rows = pick_seed([low_loss, succeeds, close])
    assert winner == succeeds
    assert [r["seed"] for r in rows] == [1, 2, 3]


def test_a_tie_of_successes_goes_to_the_secondary_measure_then_the_loss(tmp_path: Path) -> None:
    a = _record(tmp_path, 1, 6, 0.50, 1e-3)
    b = _record(tmp_path, 2, 6, 0.60, 9e-3)
    assert pick_seed([a, b])[0] == b
    c = _record(tmp_path, 3, 6, 0.60, 1e-3)
    assert pick_seed([a, b, c])[0] == c


def test_runs_that_differ_in_more_than_the_seed_are_refused(tmp_path: Path) -> None:
    a = _record(tmp_path, 1, 6, 0.5, 1e-3)
    b = _record(tmp_path, 2, 6, 0.5, 1e-3, lr=1e-3)
    with pytest.raises(SeedPickError, match="differs in lr"):
        pick_seed([a, b])
    with pytest.raises(SeedPickError, match="seed 1 again"):
        pick_seed([a, a])


def test_a_record_from_before_an_option_existed_trained_as_its_default(tmp_path: Path) -> None:
    old = _record(tmp_path, 1, 6, 0.5, 1e-3)
    new = _record(tmp_path, 2, 7, 0.5, 1e-3, window_history="prime")
    assert pick_seed([old, new])[0] == new
    other = _record(tmp_path, 3, 7, 0.5, 1e-3, window_history="trial")
    with pytest.raises(SeedPickError, match="differs in window_history"):
        pick_seed([old, other])


def test_the_command_copies_the_winner(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a = _record(tmp_path, 1, 4, 0.5, 1e-3)
    b = _record(tmp_path, 2, 10, 0.5, 1e-3)
    out = tmp_path / "shipped" / "erasing-2layers-sm2sm-ar.onnx"
    out.parent.mkdir()
    assert main(["pick-seed", str(a), str(b), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "| 2 **(picked)** |" in text and "10/12" in text
    assert out.read_bytes() == b"model of seed 2"
    assert json.loads(out.with_name("erasing-2layers-sm2sm-ar.train.json").read_text())["recipe"]["seed"] == 2


def test_a_record_without_closed_loop_selection_is_a_clear_error(tmp_path: Path,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    a = _record(tmp_path, 1, 4, 0.5, 1e-3)
    record = json.loads(a.read_text())
    del record["selection"]
    a.write_text(json.dumps(record))
    assert main(["pick-seed", str(a)]) == 2
    assert "not selected in closed loop" in capsys.readouterr().err
