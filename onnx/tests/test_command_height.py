"""command-height: the commanded tip's height above the paper over the inked steps of a
closed-loop trial, per paper height, and clear errors for what is not a trial."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bilateral_train.cli import main
from bilateral_train.kinematics import shift_height, tip

POSE = np.array([0.01, 0.08, 0.25])  # a writing posture, rad


def write_trial(folder: Path, paper_m: float, above_m: float, seconds: float = 10.0) -> None:
    """A trial whose command stands `above_m` over the paper while the pen writes (from 2 s on),
    and 30 mm above it while the pen is up (before 2 s: never counted)."""
    n = int(seconds * 1000) + 1
    names = ["time_s", "theta_cmd1", "theta_cmd2", "theta_cmd3", "paper_height_m", "marking"]
    samples = np.zeros(n, dtype=[(name, "<f8") for name in names[:-1]] + [("marking", "u1")])
    samples["time_s"] = np.arange(n) / 1000.0
    pen_down = samples["time_s"] >= 2.0
    base_z = tip(POSE)[2]
    for down in (False, True):
        values = np.zeros(18)
        values[:3] = POSE
        target = paper_m + (above_m if down else 0.03)
        theta = shift_height(values, target - base_z)[:3]
        where = pen_down if down else ~pen_down
        for j in range(3):
            samples[f"theta_cmd{j + 1}"][where] = theta[j]
    samples["paper_height_m"] = paper_m
    samples["marking"] = pen_down
    folder.mkdir(parents=True)
    np.save(folder / "samples.npy", samples)


def test_the_commanded_height_over_the_inked_steps_per_paper_height(tmp_path: Path,
                                                                    capsys: pytest.CaptureFixture[str]) -> None:
    run = tmp_path / "eval" / "model"
    write_trial(run / "trial-000", 0.055, -0.001)
    write_trial(run / "trial-001", 0.065, 0.009)
    write_trial(run / "trial-002", 0.065, 0.0005)
    assert main(["command-height", str(tmp_path / "eval")]) == 0
    out = capsys.readouterr().out
    assert "paper at 55 mm, 1 trials (0 without ink): -1.0" in out
    assert "paper at 65 mm, 2 trials (0 without ink): +9.0 +0.5" in out
    assert "trial-001: +9.0 [+9.0, +9.0]" in out


def test_what_is_not_a_trial_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["command-height", str(tmp_path / "nowhere")]) == 2
    assert "nowhere: no such folder" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["command-height", str(tmp_path / "empty")]) == 2
    assert "no trial folder (samples.npy) in it" in capsys.readouterr().err
    (tmp_path / "bad").mkdir()
    np.save(tmp_path / "bad" / "samples.npy", np.zeros(3, dtype=[("time_s", "<f8")]))
    assert main(["command-height", str(tmp_path / "bad")]) == 2
    assert "no theta_cmd1, theta_cmd2, theta_cmd3, paper_height_m, marking" in capsys.readouterr().err
