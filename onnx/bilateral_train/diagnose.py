"""`python -m bilateral_train first-command MODEL.onnx --data DIR`: how far a model's first
commands are from the demonstration, as the runtime makes them (onnxruntime, zero state, the
declared priming, sm2sm's virtual master), on the held-out trials of DIR (every phase offset).

The error of step k is the distance of the commanded tool tip (the Touch's forward kinematics
of the commanded θ) from the recorded one at t = 20 k ms: the master's for s2m and sm2sm, the
slave's for s2s. Offline, with the recorded slave as the measured state. Beside it, the mean
path from the recorded tip at t = 0 of the commanded and the recorded tip: where the writer
starts a letter after a still lead-in, it shows when and which way the model sets off (writing
B's stem runs along −y, its bowls along +x)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import onnxruntime

from . import contract
from .dataset import downsample, load_dataset
from .kinematics import tip



class OfflineRuntime:
    """A model run as the runtime runs it (onnxruntime, zero state, the declared priming,
    sm2sm's virtual master fed back), on recorded inputs: the demonstration's measured state."""

    def __init__(self, model: Path) -> None:
        meta = contract.check_file(model)
        self.kind = meta["bilateral.kind"]
        self.prime = int(meta.get("bilateral.prime_steps", "0"))
        self.layers, self.units = int(meta["bilateral.layers"]), int(meta["bilateral.units"])
        self.lo = {side: np.array(contract.parse_floats(meta[f"bilateral.{side}_min"])) for side in ("input", "output")}
        hi = {side: np.array(contract.parse_floats(meta[f"bilateral.{side}_max"])) for side in ("input", "output")}
        self.span = {side: np.where(hi[side] - self.lo[side] == 0, 1.0, hi[side] - self.lo[side]) for side in hi}
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = 1
        self.session = onnxruntime.InferenceSession(str(model), options, providers=["CPUExecutionProvider"])

    def run(self, sequence: np.ndarray, steps: int) -> np.ndarray:
        """The model's outputs [steps, n_out] (SI units) for the first `steps` 20 ms steps of
        `sequence` [≥ steps, 18] (contract.VALUES order)."""
        h = np.zeros((self.layers, 1, self.units), np.float32)
        c = np.zeros_like(h)
        master = np.concatenate((sequence[0, :6], -sequence[0, 6:9]))  # the initial virtual master
        outputs = []
        for k in range(steps):
            x = sequence[k, :9] if self.kind != "sm2sm" else np.concatenate((sequence[k, :9], master))
            state = ((x - self.lo["input"]) / self.span["input"]).astype(np.float32)[None]
            for _ in range(self.prime if k == 0 else 0):
                _, h, c = self.session.run(None, {"state_in": state, "h_in": h, "c_in": c})
            out, h, c = self.session.run(None, {"state_in": state, "h_in": h, "c_in": c})
            y = out[0].astype(np.float64) * self.span["output"] + self.lo["output"]
            if self.kind == "sm2sm":
                master = y[9:18]
            outputs.append(y)
        return np.array(outputs)


def first_command_errors(model: Path, data: list[Path], steps: int = 5, where: tuple[str, ...] = ()) -> dict[str, Any]:
    runtime = OfflineRuntime(model)
    kind = runtime.kind
    commanded = {"s2s": slice(0, 3), "s2m": slice(0, 3), "sm2sm": slice(9, 12)}[kind]  # θ of the command
    recorded = slice(0, 3) if kind == "s2s" else slice(9, 12)  # in the dataset's 18 values
    errors, command_paths, demo_paths = [], [], []
    dataset = load_dataset(data, where)
    for trial in dataset.validation:
        for sequence in downsample(trial.values):
            row, command_path, demo_path = [], [], []
            start = tip(sequence[0, recorded])
            for k, y in enumerate(runtime.run(sequence, steps)):
                command_tip, recorded_tip = tip(y[commanded]), tip(sequence[k + 1, recorded])
                row.append(np.linalg.norm(command_tip - recorded_tip) * 1e3)
                command_path.append((command_tip - start) * 1e3)
                demo_path.append((recorded_tip - start) * 1e3)
            errors.append(row)
            command_paths.append(command_path)
            demo_paths.append(demo_path)
    e = np.array(errors)
    return {
        "model": str(model), "kind": kind, "prime_steps": runtime.prime,
        "validation_trials": [t.name for t in dataset.validation], "sequences": len(e),
        "mean_mm": e.mean(axis=0).tolist(), "max_mm": e.max(axis=0).tolist(),
        "command_path_mm": np.mean(command_paths, axis=0).tolist(),
        "demonstration_path_mm": np.mean(demo_paths, axis=0).tolist(),
    }


def report(result: dict[str, Any]) -> str:
    lines = [f"{result['model']}: {result['kind']}, prime_steps {result['prime_steps']}, "
             f"{result['sequences']} sequences of {', '.join(result['validation_trials'])}",
             "  step (20 ms)  tip error mean / max (mm)   mean path from t = 0 (x, y, z mm): command | demonstration"]
    for k, (mean, worst, command, demo) in enumerate(zip(result["mean_mm"], result["max_mm"],
                                                          result["command_path_mm"],
                                                          result["demonstration_path_mm"]), start=1):
        path = " ".join(f"{v:6.1f}" for v in command) + " | " + " ".join(f"{v:6.1f}" for v in demo)
        lines.append(f"  {k:>4}          {mean:6.2f} / {worst:6.2f}          {path}")
    return "\n".join(lines)
