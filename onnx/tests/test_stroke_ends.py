"""stroke-ends: how far each inked stroke ends past the slave's position command, signed along
the stroke, and clear errors for what is not a trial."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bilateral_train.cli import main
from bilateral_train.kinematics import tip

POSE = np.array([0.01, 0.08, 0.25])  # a writing posture, rad


def write_trial(folder: Path, ends_m: list[float]) -> None:
    """A trial whose command holds still at POSE's tip while the pen draws strokes down −y from
    30 mm above it to `ends_m[k]` below it (negative: short of it), 0.6 s each, 0.4 s apart, with
    a 20 ms touch-down between (too short to count)."""
    n = 1000 * len(ends_m) + 500
    names = ["time_s", "theta_cmd1", "theta_cmd2", "theta_cmd3", "tip_s_x", "tip_s_y", "paper_height_m"]
    samples = np.zeros(n, dtype=[(name, "<f8") for name in names] + [("marking", "u1")])
    samples["time_s"] = np.arange(n) / 1000.0
    for j in range(3):
        samples[f"theta_cmd{j + 1}"] = POSE[j]
    x, y, _ = tip(POSE)
    samples["tip_s_x"], samples["tip_s_y"], samples["paper_height_m"] = x, y + 0.03, 0.055
    for k, end in enumerate(ends_m):
        first = 1000 * k + 100
        stroke = slice(first, first + 600)
        samples["tip_s_y"][stroke] = y + np.linspace(0.03, -end, 600)
        samples["marking"][stroke] = 1
        samples["marking"][first + 700: first + 720] = 1
    folder.mkdir(parents=True)
    np.save(folder / "samples.npy", samples)


def test_the_ink_past_the_command_signed_along_each_stroke(tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    write_trial(tmp_path / "eval" / "model" / "trial-000", [0.005, -0.001])
    write_trial(tmp_path / "eval" / "model" / "trial-001", [0.003, 0.0])
    assert main(["stroke-ends", str(tmp_path / "eval"), "--strokes", "3"]) == 0
    out = capsys.readouterr().out
    assert "paper at 55 mm, 2 trials" in out
    assert "stroke 1: mean +4.0, max +5.0 (2 trials)" in out
    assert "stroke 2: mean -0.5, max +0.0 (2 trials)" in out
    assert "stroke 3" not in out  # the 20 ms touch-downs are not strokes
    assert "trial-000 (theta_cmd): 0.10-0.70s 35mm +5.0 1.10-1.70s 29mm -1.0" in out


def test_what_is_not_a_trial_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["stroke-ends", str(tmp_path / "nowhere")]) == 2
    assert "nowhere: no such folder" in capsys.readouterr().err
    (tmp_path / "bad").mkdir()
    np.save(tmp_path / "bad" / "samples.npy", np.zeros(3, dtype=[("time_s", "<f8")]))
    assert main(["stroke-ends", str(tmp_path / "bad")]) == 2
    assert "no theta_m1, theta_m2, theta_m3, tip_s_x, tip_s_y, marking" in capsys.readouterr().err
