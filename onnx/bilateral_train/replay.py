"""`python -m bilateral_train replay-model SAMPLES.npy --out M.onnx`: a recording as a "model".

The file is an sm2sm policy under the contract (onnx/CONTRACT.md) whose step k outputs the
recorded state at t = 20 (k + 1) ms, whatever it is fed: `bilateral run` then drives the slave
with the demonstration's own master, through the real processes. What it answers:

- does the closed loop reproduce a demonstration from its master alone (a hardware setup, a
  change to the controller or the world)?
- is an augmentation a demonstration the world accepts (`--height-shift-m`: the recording as
  `--height-shift-m` in training moves it, run at the height it was moved to)?
- how precise must a policy's force command be (`--torque-noise-nm`: low-pass Gaussian noise
  on the master torques, the command's force channel)?

Its step counter rides in the hidden state (one layer of one unit): h counts the steps taken,
c passes through, so a trial's zero state starts it at the recording's first step."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from . import contract
from .dataset import load_samples
from .kinematics import shift_height

MASTER_TORQUE = slice(15, 18)  # tau_m1..3 in contract.VALUES


class ReplayError(ValueError):
    """A replay that cannot be made (bad option, a shift out of the arm's reach)."""


def replay_rows(values: np.ndarray, height_shift_m: float = 0.0, torque_noise_nm: float = 0.0,
                noise_time_s: float = 0.2, noise_seed: int = 0) -> np.ndarray:
    """The 18 values the replay outputs, one row per 20 ms step: the recording at records 20,
    40, …, moved and perturbed as asked."""
    if not (np.isfinite(torque_noise_nm) and torque_noise_nm >= 0):
        raise ReplayError(f"--torque-noise-nm must be ≥ 0, got {torque_noise_nm}")
    if not (np.isfinite(noise_time_s) and noise_time_s > 0):
        raise ReplayError(f"--noise-time-s must be > 0, got {noise_time_s}")
    if height_shift_m:
        try:
            values = shift_height(values, height_shift_m)
        except ValueError as error:
            raise ReplayError(str(error)) from error
    rows = values[contract.RECORDS_PER_STEP::contract.RECORDS_PER_STEP].copy()
    if torque_noise_nm:
        # AR(1) per joint at the model's step: stationary, rms torque_noise_nm, correlation
        # time noise_time_s (shared::control::perturbation draws the same kind on the slave).
        rng = np.random.default_rng(noise_seed)
        a = np.exp(-contract.STEP_PERIOD_S / noise_time_s)
        x = rng.standard_normal(3)
        for row in rows:
            x = a * x + np.sqrt(1 - a * a) * rng.standard_normal(3)
            row[MASTER_TORQUE] += torque_noise_nm * x
    return rows


def replay_model(rows: np.ndarray, task: str, conditions: str | None, described: str) -> onnx.ModelProto:
    """The contract's sm2sm graph that outputs `rows` [steps, 18] one step at a time, then
    holds the last."""
    if task not in contract.TASKS:
        raise ReplayError(f"--task must be one of {', '.join(contract.TASKS)}, got {task!r}")
    low, high = rows.min(axis=0), rows.max(axis=0)
    span = np.where(high > low, high - low, 1.0)
    # A margin, so the runtime's out-of-range check has room for the measured slave.
    low, high = low - 0.05 * span, high + 0.05 * span
    table = ((rows - low) / (high - low)).astype(np.float32)
    nodes = [
        helper.make_node("Reshape", ["h_in", "one_element"], ["steps_taken"]),
        helper.make_node("Cast", ["steps_taken"], ["step"], to=TensorProto.INT64),
        helper.make_node("Min", ["step", "last_step"], ["row"]),
        helper.make_node("Gather", ["table", "row"], ["state_out"], axis=0),
        helper.make_node("Add", ["h_in", "one_step"], ["h_out"]),
        helper.make_node("Identity", ["c_in"], ["c_out"]),
    ]
    initialisers = [
        numpy_helper.from_array(table, "table"),
        numpy_helper.from_array(np.array([1], np.int64), "one_element"),
        numpy_helper.from_array(np.array([len(table) - 1], np.int64), "last_step"),
        numpy_helper.from_array(np.ones((1, 1, 1), np.float32), "one_step"),
    ]
    n = len(contract.VALUES)
    tensor = lambda name, shape: helper.make_tensor_value_info(name, TensorProto.FLOAT, shape)  # noqa: E731
    graph = helper.make_graph(
        nodes, "replay",
        [tensor("state_in", [1, n]), tensor("h_in", [1, 1, 1]), tensor("c_in", [1, 1, 1])],
        [tensor("state_out", [1, n]), tensor("h_out", [1, 1, 1]), tensor("c_out", [1, 1, 1])],
        initialisers)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    names = contract.input_layout("sm2sm")
    units = ",".join(contract.unit_of(v) for v in names)
    metadata = {
        "bilateral.contract": contract.CONTRACT_VERSION,
        "bilateral.kind": "sm2sm",
        "bilateral.training": "teacher-forcing",
        "bilateral.ar_reset_steps": "0",
        "bilateral.task": task,
        "bilateral.layers": "1",
        "bilateral.units": "1",
        "bilateral.step_period_s": f"{contract.STEP_PERIOD_S:g}",
        "bilateral.input_layout": ",".join(names),
        "bilateral.output_layout": ",".join(names),
        "bilateral.input_units": units,
        "bilateral.output_units": units,
        "bilateral.input_min": contract.format_floats(low),
        "bilateral.input_max": contract.format_floats(high),
        "bilateral.output_min": contract.format_floats(low),
        "bilateral.output_max": contract.format_floats(high),
        "bilateral.epochs": "0",
        "bilateral.dataset": described,
        "bilateral.seed": "0",
        "bilateral.prime_steps": "0",
    } | ({"bilateral.conditions": conditions} if conditions else {})
    for key, value in metadata.items():
        model.metadata_props.add(key=key, value=value)
    contract.check_model(model, described)
    return model


def write_replay(samples: Path, out: Path, task: str, conditions: str | None = None, height_shift_m: float = 0.0,
                 torque_noise_nm: float = 0.0, noise_time_s: float = 0.2, noise_seed: int = 0) -> int:
    """Writes the replay of `samples` to `out`; returns its steps."""
    if out.suffix != ".onnx":
        raise ReplayError(f"--out {out}: expected a .onnx file name")
    rows = replay_rows(load_samples(samples), height_shift_m, torque_noise_nm, noise_time_s, noise_seed)
    described = (f"replay of {samples}" + (f", moved {height_shift_m * 1e3:+g} mm" if height_shift_m else "")
                 + (f", master torque noise {torque_noise_nm:g} N*m rms ({noise_time_s:g} s, seed {noise_seed})"
                    if torque_noise_nm else ""))
    onnx.save(replay_model(rows, task, conditions, described), str(out))
    return len(rows)
