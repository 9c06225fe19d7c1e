"""Every user error: one line naming the file or option, exit status 2, no traceback."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from synthetic import make_set

PACKAGE_ROOT = Path(__file__).resolve().parents[1]


def break_schema_missing(s: Path) -> str:
    (s / "schema.json").unlink()
    return f"{s / 'schema.json'}: missing"


def break_samples_missing(s: Path) -> str:
    (s / "trial-002/samples.npy").unlink()
    return f"{s / 'trial-002/samples.npy'}: missing"


def break_trial_folder(s: Path) -> str:
    (s / "trial-002/samples.npy").unlink()
    (s / "trial-002/summary.json").unlink()
    (s / "trial-002").rmdir()
    return f"{s / 'trial-002'}: listed in"


def break_samples_garbage(s: Path) -> str:
    (s / "trial-000/samples.npy").write_bytes(b"not an npy file")
    return f"{s / 'trial-000/samples.npy'}: not a readable .npy file"


def break_dtype(s: Path) -> str:
    schema = json.loads((s / "schema.json").read_text())
    schema["files"]["samples.npy"]["fields"][2]["dtype"] = "<f4"
    (s / "schema.json").write_text(json.dumps(schema))
    return "field theta_s1 is <f8, but"


def break_undescribed_field(s: Path) -> str:
    schema = json.loads((s / "schema.json").read_text())
    schema["files"]["samples.npy"]["fields"].pop()
    (s / "schema.json").write_text(json.dumps(schema))
    return "does not describe: model_steps"


def break_unknown_role(s: Path) -> str:
    schema = json.loads((s / "schema.json").read_text())
    schema["files"]["samples.npy"]["fields"][3]["role"] = "mystery"
    (s / "schema.json").write_text(json.dumps(schema))
    return "role 'mystery' is not one of 'roles'"


def break_schema_json(s: Path) -> str:
    (s / "schema.json").write_text("{ not json")
    return f"{s / 'schema.json'}: not valid JSON"


def break_schema_version(s: Path) -> str:
    schema = json.loads((s / "schema.json").read_text())
    schema["schema"] = "something/else"
    (s / "schema.json").write_text(json.dumps(schema))
    return "'schema' must be 'bilateral.dataset/N'"


def break_index_missing(s: Path) -> str:
    (s / "index.json").unlink()
    return f"{s / 'index.json'}: missing"


def break_gap(s: Path) -> str:
    path = s / "trial-000/samples.npy"
    a = np.load(path)
    np.save(path, np.delete(a, 100))
    return "cycles are not consecutive: row 100 has cycle 101 after 99"


BROKEN: dict[str, Callable[[Path], str]] = {
    "schema missing": break_schema_missing,
    "samples missing": break_samples_missing,
    "trial folder missing": break_trial_folder,
    "samples not npy": break_samples_garbage,
    "dtype mismatch": break_dtype,
    "field not in schema": break_undescribed_field,
    "unknown role": break_unknown_role,
    "schema not json": break_schema_json,
    "schema version": break_schema_version,
    "index missing": break_index_missing,
    "cycle gap": break_gap,
}


def assert_user_error(status: int, stderr: str, *needles: str) -> None:
    assert status == 2, stderr
    assert stderr.startswith("bilateral export: error: "), stderr
    assert "Traceback" not in stderr
    for needle in needles:
        assert needle in stderr, stderr


@pytest.mark.parametrize("case", BROKEN)
def test_broken_set_is_named(case: str, tmp_path: Path, export) -> None:
    s = make_set(tmp_path, trials=3, rows=201)
    needle = BROKEN[case](s)
    status, _, stderr = export("lerobot", tmp_path / "out", s)
    assert_user_error(status, stderr, needle)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("rate", ["30", "0", "-50", "3000"])
def test_rate_must_divide_the_control_rate(
    rate: str, tmp_path: Path, demo_set: Path, export
) -> None:
    status, _, stderr = export("robomimic", tmp_path / "out", demo_set, "--rate-hz", rate)
    assert_user_error(status, stderr, f"--rate-hz {rate}: must divide the control rate 1000 Hz")


def test_rate_and_fps_must_agree(tmp_path: Path, demo_set: Path, export) -> None:
    status, _, stderr = export("act", tmp_path / "o", demo_set, "--rate-hz", "50", "--fps", "100")
    assert_user_error(status, stderr, "--rate-hz 50 and --fps 100 disagree")


def test_non_empty_out_needs_force(tmp_path: Path, demo_set: Path, export) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    status, _, stderr = export("lerobot", out, demo_set)
    assert_user_error(status, stderr, f"{out}: exists and is not empty; pass --force")
    status, _, stderr = export("lerobot", out, demo_set, "--force")
    assert_user_error(status, stderr, "holds no bilateral_export.json of a previous export")
    assert (out / "notes.txt").read_text() == "mine"


def test_empty_out_is_fine(tmp_path: Path, demo_set: Path, export) -> None:
    (tmp_path / "out").mkdir()
    status, _, stderr = export("act", tmp_path / "out", demo_set)
    assert status == 0, stderr


def test_out_inside_a_set_is_refused(demo_set: Path, export) -> None:
    status, _, stderr = export("lerobot", demo_set / "export", demo_set)
    assert_user_error(status, stderr, "overlaps the set")


def test_sets_must_not_mix_demonstrations_and_runs(
    demo_set: Path, auto_set: Path, tmp_path: Path, export
) -> None:
    status, _, stderr = export("lerobot", tmp_path / "o", demo_set, auto_set)
    assert_user_error(status, stderr, f"{auto_set} holds autonomous runs", "export them separately")


def test_missing_set_folder(tmp_path: Path, export) -> None:
    status, _, stderr = export("lerobot", tmp_path / "o", tmp_path / "nowhere")
    assert_user_error(status, stderr, f"{tmp_path / 'nowhere'}: not a folder")


def test_a_set_of_only_lost_trials_has_nothing_to_export(tmp_path: Path, export) -> None:
    s = make_set(tmp_path, trials=2, lost=(0, 1))
    status, _, stderr = export("lerobot", tmp_path / "o", s)
    assert_user_error(status, stderr, "nothing to export")


def test_same_set_twice(tmp_path: Path, demo_set: Path, export) -> None:
    status, _, stderr = export("lerobot", tmp_path / "o", demo_set, demo_set)
    assert_user_error(status, stderr, "given twice")


def run_module(*args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(PACKAGE_ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "bilateral_export", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )


def test_the_module_exits_2_without_a_traceback(tmp_path: Path) -> None:
    s = make_set(tmp_path, trials=1, rows=50)
    (s / "schema.json").unlink()
    done = run_module("--format", "lerobot", "--out", str(tmp_path / "o"), str(s))
    assert done.returncode == 2
    assert (
        done.stderr == f"bilateral export: error: {s / 'schema.json'}: missing (the set was "
        "recorded before sets carried their schema); export it with `bilateral export`, or "
        "pass --schema FILE\n"
    )
    usage = run_module("--format", "tfrecord", "--out", str(tmp_path / "o"), str(s))
    assert usage.returncode == 2 and "bilateral export: error: argument --format" in usage.stderr
    assert "Traceback" not in usage.stderr


def test_sets_must_share_a_schema_layout(tmp_path: Path, export) -> None:
    a, b = make_set(tmp_path, "a", trials=1), make_set(tmp_path, "b", trials=1)
    schema = json.loads((b / "schema.json").read_text())
    schema["files"]["samples.npy"]["fields"][2]["unit"] = "deg"
    (b / "schema.json").write_text(json.dumps(schema))
    status, _, stderr = export("lerobot", tmp_path / "o", a, b)
    assert_user_error(status, stderr, f"{b / 'schema.json'}: its fields or rate differ")


def test_out_that_is_a_file(tmp_path: Path, demo_set: Path, export) -> None:
    (tmp_path / "o").write_text("")
    status, _, stderr = export("act", tmp_path / "o", demo_set)
    assert_user_error(status, stderr, f"{tmp_path / 'o'}: exists and is not a folder")
