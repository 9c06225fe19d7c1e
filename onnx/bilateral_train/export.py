"""Export of a checkpoint's best weights as the contract's single-step ONNX model, checked
against PyTorch on a multi-step rollout of real data before the file is written."""

from __future__ import annotations

import io
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import onnx
import onnxruntime
import torch

from . import contract
from .model import Policy, SingleStep

# Max difference PyTorch vs onnxruntime (see max_abs_difference and CONTRACT.md): 1e-4 on
# normalised outputs and h (both O(1)), of c relative to max(1, |c|). float32 resolves 1.2e-7
# at 1; two correct implementations (PyTorch's fused LSTM, onnxruntime's LSTM op) sum in
# different orders, and over a 150-step rollout through 6 layers that reached 1.02e-5 (a correct
# drawing snapshot); an export bug (gate order, a dropped bias, a state not fed back) is
# >= 1e-2. 1e-4 of a normalised range is 0.1 mrad for a 1 rad joint range, 0.01 mm at the tip.
TOLERANCE = 1e-4


class ExportError(RuntimeError):
    """The exported graph does not reproduce the PyTorch policy."""


def shipped(checkpoint: dict[str, Any]) -> dict[str, Any]:
    """The snapshot a checkpoint ships: the closed-loop pick where the run selected in closed
    loop and scored at least one snapshot, else the best validation epoch. Returns a dict with
    `epoch`, `val_loss`, `state`."""
    pick = (checkpoint.get("selection") or {}).get("pick")
    return pick if pick is not None else checkpoint["best"]


def policy_from_state(recipe: dict[str, Any], state: dict[str, Any]) -> Policy:
    policy = Policy(
        len(contract.input_layout(recipe["kind"])),
        len(contract.output_layout(recipe["kind"])),
        recipe["layers"],
        recipe["units"],
    )
    policy.load_state_dict(state)
    return policy.eval()


def policy_from_checkpoint(checkpoint: dict[str, Any]) -> Policy:
    """The policy the checkpoint ships (see `shipped`)."""
    return policy_from_state(checkpoint["recipe"], shipped(checkpoint)["state"])


def metadata_for(checkpoint: dict[str, Any], snapshot: dict[str, Any] | None = None) -> dict[str, str]:
    """The contract's metadata for `snapshot` (epoch, val_loss; default: the shipped one)."""
    recipe = checkpoint["recipe"]
    snapshot = snapshot if snapshot is not None else shipped(checkpoint)
    kind = recipe["kind"]
    minimum = dict(zip(contract.VALUES, checkpoint["normaliser"]["min"]))
    maximum = dict(zip(contract.VALUES, checkpoint["normaliser"]["max"]))
    inputs, outputs = contract.input_layout(kind), contract.output_layout(kind)
    return {
        "bilateral.contract": contract.CONTRACT_VERSION,
        "bilateral.kind": kind,
        "bilateral.training": recipe["training"],
        "bilateral.ar_reset_steps": str(recipe["ar_reset_steps"] if recipe["training"] == "autoregressive" else 0),
        "bilateral.task": checkpoint["task"],
        "bilateral.layers": str(recipe["layers"]),
        "bilateral.units": str(recipe["units"]),
        "bilateral.step_period_s": f"{contract.STEP_PERIOD_S:g}",
        "bilateral.input_layout": ",".join(inputs),
        "bilateral.output_layout": ",".join(outputs),
        "bilateral.input_units": ",".join(contract.unit_of(v) for v in inputs),
        "bilateral.output_units": ",".join(contract.unit_of(v) for v in outputs),
        "bilateral.input_min": contract.format_floats([minimum[v] for v in inputs]),
        "bilateral.input_max": contract.format_floats([maximum[v] for v in inputs]),
        "bilateral.output_min": contract.format_floats([minimum[v] for v in outputs]),
        "bilateral.output_max": contract.format_floats([maximum[v] for v in outputs]),
        "bilateral.epochs": str(len(checkpoint["history"])),
        "bilateral.dataset": checkpoint["dataset"],
        "bilateral.seed": str(recipe["seed"]),
        "bilateral.best_epoch": str(snapshot["epoch"]),
        "bilateral.val_loss": f"{snapshot['val_loss']:.6g}",
        "bilateral.prime_steps": str(recipe.get("prime_steps", 0)),
    } | ({"bilateral.conditions": ",".join(recipe["where"])} if recipe.get("where") else {}) \
      | ({"bilateral.init_from": checkpoint["init_from"]} if checkpoint["init_from"] else {}) \
      | ({"bilateral.ar_feedback": recipe.get("ar_feedback", "all")} if recipe["training"] == "autoregressive" else {}) \
      | selection_metadata(checkpoint)


def selection_metadata(checkpoint: dict[str, Any]) -> dict[str, str]:
    """The informative selection keys (CONTRACT.md): how the weights were chosen, on what
    split, every snapshot's closed-loop score."""
    selection = checkpoint.get("selection")
    if not selection:
        return {"bilateral.selection": "validation-loss"}
    split = selection["split"]
    scores = ",".join(
        f"{s['epoch']}:{s['successes']}/{s['trials']}" if s.get("skipped") is None else f"{s['epoch']}:skipped"
        for s in selection["snapshots"]
    )
    pick = selection.get("pick")
    meta = {
        "bilateral.selection": "closed-loop" if pick is not None else "validation-loss (no snapshot scored)",
        "bilateral.selection_split": (
            f"{split['name']}: {len(split['conditions'])} conditions x seeds {','.join(map(str, split['seeds']))}: "
            + "; ".join(split["conditions"])
        ),
        "bilateral.selection_scores": scores,
    }
    if pick is not None:
        meta["bilateral.selection_score"] = f"{pick['successes']}/{pick['trials']} (secondary {pick['secondary']:.3g})"
    return meta


def to_onnx(policy: Policy) -> bytes:
    step = SingleStep(policy).eval()
    shape = (policy.lstm.num_layers, 1, policy.lstm.hidden_size)
    example = (torch.zeros(1, policy.lstm.input_size), torch.zeros(shape), torch.zeros(shape))
    buffer = io.BytesIO()
    with warnings.catch_warnings():
        # The legacy exporter is chosen on purpose (one file, the ONNX LSTM op); it warns of
        # its deprecation, of tracing and of LSTM batch sizes (ours is 1, states are inputs).
        warnings.filterwarnings("ignore", category=DeprecationWarning)
        warnings.filterwarnings("ignore", message=".*batch_size other than 1.*")
        warnings.filterwarnings("ignore", category=torch.jit.TracerWarning)
        torch.onnx.export(
            step,
            example,
            buffer,
            input_names=list(contract.INPUT_NAMES),
            output_names=list(contract.OUTPUT_NAMES),
            dynamo=False,
            opset_version=17,
        )
    return buffer.getvalue()


def max_abs_difference(policy: Policy, graph: bytes, inputs: torch.Tensor) -> float:
    """Runs `inputs` [steps, n_in] through the policy as a sequence in PyTorch and step by step
    in onnxruntime (h, c fed back). Returns the largest difference of any step's output and of
    the final h, and of the final c relative to max(1, |c|): the cell state is unbounded (|c|
    reaches 45 in the drawing models, where one float32 step is 4e-6), h and outputs are not."""
    with torch.no_grad():
        hidden, (h_ref, c_ref) = policy.lstm(inputs[:, None, :])
        expected = policy.head(hidden)[:, 0, :].numpy()
    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads = 1
    session = onnxruntime.InferenceSession(graph, options, providers=["CPUExecutionProvider"])
    shape = (policy.lstm.num_layers, 1, policy.lstm.hidden_size)
    h, c = np.zeros(shape, np.float32), np.zeros(shape, np.float32)
    outputs = []
    for state in inputs.numpy():
        out, h, c = session.run(list(contract.OUTPUT_NAMES), {"state_in": state[None, :], "h_in": h, "c_in": c})
        outputs.append(out[0])
    return float(max(
        np.abs(np.stack(outputs) - expected).max(),
        np.abs(h - h_ref.numpy()).max(),
        (np.abs(c - c_ref.numpy()) / np.maximum(1.0, np.abs(c_ref.numpy()))).max(),
    ))


def export_checkpoint(checkpoint: dict[str, Any], out: Path) -> float:
    """Writes the shipped snapshot (`shipped`) to `out` and returns the achieved max abs
    difference; raises ExportError when it exceeds TOLERANCE (nothing is written then)."""
    return export_snapshot(checkpoint, shipped(checkpoint), out)


def export_snapshot(checkpoint: dict[str, Any], snapshot: dict[str, Any], out: Path) -> float:
    """Writes `snapshot` (`epoch`, `val_loss`, `state`) of the checkpoint's run to `out`, checked
    like export_checkpoint."""
    policy = policy_from_state(checkpoint["recipe"], snapshot["state"])
    graph = to_onnx(policy)
    inputs = checkpoint["verify_inputs"]
    difference = max_abs_difference(policy, graph, inputs)
    if not difference <= TOLERANCE:
        raise ExportError(
            f"{out}: onnxruntime differs from PyTorch by {difference:.3g} (> {TOLERANCE:g}) over a "
            f"{len(inputs)}-step rollout; the model was not written"
        )
    model = onnx.load_from_string(graph)
    model.doc_string = "Bilateral control imitation policy, one 20 ms step; see onnx/CONTRACT.md"
    metadata = metadata_for(checkpoint, snapshot) | {"bilateral.export_max_abs_diff": f"{difference:.3g}"}
    for key, value in metadata.items():
        model.metadata_props.add(key=key, value=value)
    onnx.checker.check_model(model)
    contract.check_model(model, str(out))
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.name + ".partial")
    onnx.save(model, str(partial))
    os.replace(partial, out)
    return difference
