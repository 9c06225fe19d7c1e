"""`replay-model`: a recording as a contract model that replays its master, offline through
onnxruntime and through the real `bilateral run`."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import onnxruntime
import pytest

from bilateral_train import contract
from bilateral_train.cli import main
from bilateral_train.dataset import load_samples
from bilateral_train.kinematics import shift_height
from bilateral_train.replay import replay_rows
from bilateral_train.selection import DEFAULT_BINARY as BINARY


def run_model(path: Path, steps: int) -> np.ndarray:
    """The denormalised outputs of `steps` steps from zero state, h and c fed back (as the
    runtime steps it; the input does not matter to a replay)."""
    meta = contract.check_file(path)
    low = np.array(contract.parse_floats(meta["bilateral.output_min"]))
    high = np.array(contract.parse_floats(meta["bilateral.output_max"]))
    session = onnxruntime.InferenceSession(str(path))
    h = c = np.zeros((1, 1, 1), np.float32)
    out = []
    for _ in range(steps):
        y, h, c = session.run(None, {"state_in": np.full((1, 18), 0.5, np.float32), "h_in": h, "c_in": c})
        out.append(y[0] * (high - low) + low)
    return np.array(out)


def test_the_replay_outputs_the_recording_step_by_step_then_holds(dataset: Path, tmp_path: Path) -> None:
    samples = dataset / "trial-000" / "samples.npy"
    values = load_samples(samples)
    out = tmp_path / "replay.onnx"
    assert main(["replay-model", str(samples), "--out", str(out), "--task", "drawing"]) == 0
    rows = values[20::20]
    got = run_model(out, len(rows) + 3)
    span = values.max(axis=0) - values.min(axis=0)
    # Step k is the state at 20 (k + 1) ms, to float32's resolution of the normalised value.
    np.testing.assert_allclose(got[: len(rows)], rows, atol=1e-6 * span.max() + 1e-9)
    np.testing.assert_allclose(got[len(rows):], np.repeat(rows[-1:], 3, axis=0), atol=1e-6 * span.max() + 1e-9)
    meta = contract.check_file(out)
    assert meta["bilateral.kind"] == "sm2sm" and "bilateral.conditions" not in meta
    assert meta["bilateral.dataset"] == f"replay of {samples}"


def test_a_moved_or_noisy_replay_changes_what_it_says_and_nothing_else(dataset: Path) -> None:
    values = load_samples(dataset / "trial-000" / "samples.npy")
    plain = replay_rows(values)
    np.testing.assert_allclose(replay_rows(values, height_shift_m=0.01), shift_height(values, 0.01)[20::20])
    noisy = replay_rows(values, torque_noise_nm=0.002, noise_time_s=0.2, noise_seed=3)
    np.testing.assert_array_equal(noisy[:, :15], plain[:, :15])
    difference = noisy[:, 15:] - plain[:, 15:]
    assert 0.0005 < np.sqrt((difference ** 2).mean()) < 0.004  # 0.002 rms over a few correlation times
    np.testing.assert_array_equal(noisy, replay_rows(values, torque_noise_nm=0.002, noise_seed=3))


def test_bad_options_are_refused_naming_them(dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    samples = str(dataset / "trial-000" / "samples.npy")
    for extra, message in ((["--torque-noise-nm", "-1"], "--torque-noise-nm"), (["--noise-time-s", "0"], "--noise-time-s"),
                           (["--height-shift-m", "0.5"], "out of the arm's reach")):
        assert main(["replay-model", samples, "--out", str(tmp_path / "r.onnx"), "--task", "drawing", *extra]) == 2
        assert message in capsys.readouterr().err
    assert main(["replay-model", samples, "--out", str(tmp_path / "r.txt"), "--task", "drawing"]) == 2
    assert "expected a .onnx" in capsys.readouterr().err


def tip_path(trial: Path, arm: str) -> np.ndarray:
    records = np.load(trial / "samples.npy")
    return np.stack([records[f"tip_{arm}_{axis}"] for axis in "xyz"], axis=1)


@pytest.mark.skipif(not BINARY.is_file(), reason=f"{BINARY} not built (cargo build --release --bins)")
def test_the_real_system_writes_a_demonstration_again_from_its_master_and_where_it_was_moved(tmp_path: Path) -> None:
    # A writing demonstration's master, replayed through the real processes with the same
    # seed (the same plant), writes the slave's path again; moved 10 mm up as training's
    # --height-shift-m moves it and run on a sheet 10 mm higher, it writes the same path 10 mm
    # higher and the same letters: the augmentation is a demonstration the world accepts.
    demo = tmp_path / "demo"
    common = ["--task", "writing", "--seed", "31"]
    subprocess.run([str(BINARY), "teleop", *common, "--condition", "height=55,letter=B", "--out", str(demo)],
                   check=True, capture_output=True)
    samples = demo / "trial-000" / "samples.npy"
    recorded = tip_path(demo / "trial-000", "s")
    paths, letters = {}, {}
    for shift_mm, height in ((0, 55), (10, 65)):
        model = tmp_path / f"replay{shift_mm}.onnx"
        assert main(["replay-model", str(samples), "--out", str(model), "--task", "writing", "--conditions", "letter=B",
                     "--height-shift-m", str(shift_mm / 1000)]) == 0
        out = tmp_path / f"run{shift_mm}"
        # As long as the demonstration (an autonomous run lasts the protocol's 20 s by default).
        subprocess.run([str(BINARY), "run", "--model", str(model), *common, "--condition", f"height={height},letter=B",
                        "--duration-s", "15", "--out", str(out)], check=True, capture_output=True)
        paths[shift_mm] = tip_path(out / "trial-000", "s") - np.array([0.0, 0.0, shift_mm / 1000])
        summary = json.loads((out / "trial-000" / "summary.json").read_text())
        assert summary["command_source"] == "model" and summary["faults"] == 0
        letters[shift_mm] = summary["letters_correct_in_a_row"]
    rms = lambda a, b: float(np.sqrt((np.linalg.norm(a - b, axis=1) ** 2).mean()))  # noqa: E731
    # Measured: 0.73 mm rms from the demonstration, moved 0.74 mm, 0.11 mm apart; the
    # model's command steps every 20 ms where the person's master moved every 1 ms.
    assert rms(paths[0], recorded) < 1.2e-3, f"replayed {rms(paths[0], recorded) * 1e3:.2f} mm rms from the demonstration"
    assert rms(paths[10], recorded) < 1.2e-3, f"moved: {rms(paths[10], recorded) * 1e3:.2f} mm rms"
    assert rms(paths[10], paths[0]) < 0.5e-3, f"moved against in place: {rms(paths[10], paths[0]) * 1e3:.2f} mm rms"
    assert letters[10] == letters[0] >= 3, letters
