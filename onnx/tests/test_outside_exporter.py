"""A model exported by a standalone PyTorch script written from onnx/CONTRACT.md alone (it
imports nothing of bilateral_train), run through the Rust runtime's own check
(`bilateral-inference --check`): accepted or refused exactly as the contract says.

Skipped where target/release/bilateral-inference is not built or ONNX Runtime is not found
(tests/run-all.sh builds it and sets ORT_DYLIB_PATH)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import onnx
import pytest
import torch

REPO = Path(__file__).resolve().parents[2]
CHECK = REPO / "target" / "release" / "bilateral-inference"

SLAVE = [f"{q}_s{j}" for q in ("theta", "dtheta", "tau") for j in (1, 2, 3)]
MASTER = [f"{q}_m{j}" for q in ("theta", "dtheta", "tau") for j in (1, 2, 3)]
UNITS = {"theta": "rad", "dtheta": "rad/s", "tau": "N*m"}
# Inside the robot (CONTRACT.md: θ within the soft joint limits, τ within 1.5 × the motor limit).
RANGE = {"theta": (-0.3, 0.3), "dtheta": (-3.0, 3.0), "tau": (-0.2, 0.2)}
LAYERS, HIDDEN = 2, 32


class LstmStep(torch.nn.Module):
    """One 20 ms step: (state_in [1, 18], h_in, c_in) → (state_out, h_out, c_out)."""

    def __init__(self, cell: str) -> None:
        super().__init__()
        self.cell = cell
        rnn = torch.nn.LSTM if cell == "lstm" else torch.nn.GRU
        self.rnn = rnn(18, HIDDEN, LAYERS)
        self.head = torch.nn.Linear(HIDDEN, 18)

    def forward(self, state_in, h_in, c_in):  # type: ignore[no-untyped-def]
        x = state_in.unsqueeze(0)
        if self.cell == "lstm":
            y, (h, c) = self.rnn(x, (h_in, c_in))
        else:
            y, h = self.rnn(x, h_in)
            c = c_in  # the contract: a GRU passes c through unchanged
        return torch.sigmoid(self.head(y[0])), h, c


def metadata(names: list[str]) -> dict[str, str]:
    def joined(f):  # type: ignore[no-untyped-def]
        return ",".join(f(n) for n in names)

    quantity = lambda n: n.split("_")[0]  # noqa: E731
    return {
        "bilateral.contract": "1",
        "bilateral.kind": "sm2sm",
        "bilateral.training": "teacher-forcing",
        "bilateral.ar_reset_steps": "0",
        "bilateral.task": "drawing",
        "bilateral.layers": str(LAYERS),
        "bilateral.units": str(HIDDEN),
        "bilateral.step_period_s": "0.02",
        "bilateral.input_layout": ",".join(names),
        "bilateral.output_layout": ",".join(names),
        "bilateral.input_units": joined(lambda n: UNITS[quantity(n)]),
        "bilateral.output_units": joined(lambda n: UNITS[quantity(n)]),
        "bilateral.input_min": joined(lambda n: f"{RANGE[quantity(n)][0]:.9g}"),
        "bilateral.input_max": joined(lambda n: f"{RANGE[quantity(n)][1]:.9g}"),
        "bilateral.output_min": joined(lambda n: f"{RANGE[quantity(n)][0]:.9g}"),
        "bilateral.output_max": joined(lambda n: f"{RANGE[quantity(n)][1]:.9g}"),
    }


def export(path: Path, cell: str = "lstm", edit=None, dynamic_batch: bool = False) -> Path:  # type: ignore[no-untyped-def]
    torch.manual_seed(0)
    step = LstmStep(cell).eval()
    args = (torch.zeros(1, 18), torch.zeros(LAYERS, 1, HIDDEN), torch.zeros(LAYERS, 1, HIDDEN))
    axes = None
    if dynamic_batch:
        axes = {"state_in": {0: "batch"}, "state_out": {0: "batch"}, "h_in": {1: "batch"},
                "c_in": {1: "batch"}, "h_out": {1: "batch"}, "c_out": {1: "batch"}}
    torch.onnx.export(step, args, str(path), input_names=["state_in", "h_in", "c_in"],
                      output_names=["state_out", "h_out", "c_out"], opset_version=17,
                      dynamic_axes=axes, dynamo=False)
    model = onnx.load(str(path))
    meta = metadata(SLAVE + MASTER)
    if edit is not None:
        edit(meta)
    for key, value in meta.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.save(model, str(path))
    return path


def check(path: Path) -> subprocess.CompletedProcess[str]:
    if not CHECK.is_file():
        pytest.skip(f"{CHECK} is not built (cargo build --release --bins)")
    if not os.environ.get("ORT_DYLIB_PATH"):
        pytest.skip("ORT_DYLIB_PATH is not set (ORT_DYLIB_PATH=$(bash onnx/ort-dylib.sh))")
    return subprocess.run([str(CHECK), "--model", str(path), "--check"], capture_output=True,
                          text=True, timeout=120)


def test_a_model_exported_from_the_contract_alone_is_accepted(tmp_path: Path) -> None:
    done = check(export(tmp_path / "outside.onnx"))
    assert done.returncode == 0, done.stdout + done.stderr
    assert "sm2sm" in done.stdout and "2 × 32" in done.stdout, done.stdout
    # epochs, dataset and seed are the trainer's keys, not the runtime's: absent is fine.
    assert "not stated" in done.stdout, done.stdout


def test_a_dynamic_batch_axis_and_a_gru_are_accepted(tmp_path: Path) -> None:
    done = check(export(tmp_path / "dynamic.onnx", dynamic_batch=True))
    assert done.returncode == 0, done.stdout + done.stderr
    done = check(export(tmp_path / "gru.onnx", cell="gru"))
    assert done.returncode == 0, done.stdout + done.stderr


@pytest.mark.parametrize(
    "edit, named",
    [
        (lambda m: m.pop("bilateral.output_units"), "bilateral.output_units"),
        (lambda m: m.update({"bilateral.contract": "2"}), "bilateral.contract"),
        (lambda m: m.update({"bilateral.step_period_s": "0.01"}), "bilateral.step_period_s"),
        (lambda m: m.update({"bilateral.units": "16"}), "h_in"),
        (lambda m: m.update({"bilateral.output_max": ",".join(["10"] * 18)}), "theta_s1"),
    ],
    ids=["missing-required-key", "other-contract", "other-period", "units-disagree-with-graph",
         "range-beyond-the-robot"],
)
def test_what_the_contract_forbids_is_refused_naming_it(tmp_path: Path, edit, named: str) -> None:  # type: ignore[no-untyped-def]
    done = check(export(tmp_path / "bad.onnx", edit=edit))
    assert done.returncode != 0, done.stdout
    assert named in done.stderr + done.stdout, done.stderr + done.stdout
