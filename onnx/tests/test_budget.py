"""The training-budget table: one row per record, totals per task, a clear error for a file that
is not a training record."""

import json
from pathlib import Path

import pytest

from bilateral_train.budget import BudgetError, table
from bilateral_train.cli import main


def _record(path: Path, model: str, task: str, wall_s: float, epochs: int) -> Path:
    path.write_text(json.dumps({
        "model": model, "task": task,
        "recipe": {"layers": 2, "units": 50, "window": 300},
        "epochs_used": epochs, "stopped": f"all {epochs} epochs", "best_epoch": epochs - 1,
        "best_val_loss": 0.0123, "wall_time_s": wall_s,
        "seconds_per_epoch": {"train": 1.0, "validation": 0.1}, "train_trials": ["a", "b"],
    }))
    return path


def test_rows_and_totals(tmp_path: Path) -> None:
    a = _record(tmp_path / "a.train.json", "erasing-2layers-s2s-wo-ar.onnx", "erasing", 600.0, 110)
    b = _record(tmp_path / "b.train.json", "writing-4letters-s2m-wo-ar.onnx", "writing", 1200.0, 80)
    text = table([a, b])
    assert "| `erasing-2layers-s2s-wo-ar.onnx` | 2 × 50 | 300 | 2 | 110 (all 110 epochs) | 109 | 0.0123 | 600 s | 1.00 + 0.10 s | best validation |" in text
    assert "- erasing: 10.0 min of one core" in text
    assert "- writing: 20.0 min of one core" in text
    assert "all 2 models: 30.0 min of one core (0.50 h); two runs at a time on 2 cores: about 15 min" in text


def test_not_a_record_names_the_file_and_field(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "x.train.json"
    bad.write_text(json.dumps({"model": "x"}))
    with pytest.raises(BudgetError, match=r"x\.train\.json: not a training record, no field task"):
        table([bad])
    (tmp_path / "y.train.json").write_text("{")
    assert main(["budget", str(tmp_path / "y.train.json")]) == 2
    assert "not valid JSON" in capsys.readouterr().err


def test_a_closed_loop_pick_is_shown(tmp_path: Path) -> None:
    a = _record(tmp_path / "a.train.json", "drawing-sm2sm-wo-ar.onnx", "drawing", 60.0, 150)
    record = json.loads(a.read_text()) | {"selection": {"split": {"name": "drawing-offgrid"},
                                                        "pick": {"epoch": 40, "successes": 41, "trials": 48}}}
    a.write_text(json.dumps(record))
    assert "| closed-loop pick: epoch 40, 41/48 on drawing-offgrid |" in table([a])
