"""The exported file is the contract: graph, metadata, and agreement with PyTorch."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
import onnxruntime
import pytest
import torch

from bilateral_train import contract
from bilateral_train.cli import main
from bilateral_train.dataset import load_dataset
from bilateral_train.export import policy_from_checkpoint
from bilateral_train.train import load_checkpoint

LAYERS, UNITS = 3, 8


@pytest.fixture(scope="module", params=[("s2s", "teacher-forcing"), ("s2m", "teacher-forcing"),
                                        ("sm2sm", "autoregressive")], ids=lambda p: f"{p[0]}-{p[1]}")
def exported(request: pytest.FixtureRequest, dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    kind, training = request.param
    out = tmp_path_factory.mktemp(kind) / f"{kind}.onnx"
    assert main(["train", "--data", str(dataset), "--kind", kind, "--training", training, "--epochs", "2",
                 "--layers", str(LAYERS), "--units", str(UNITS), "--window", "20", "--batch", "8",
                 "--seed", "3", "--out", str(out)]) == 0
    return out


def test_graph_and_metadata_follow_the_contract(exported: Path, dataset: Path) -> None:
    model = onnx.load(str(exported))
    meta = {p.key: p.value for p in model.metadata_props}
    not_selected = {"bilateral.init_from", "bilateral.selection_split", "bilateral.selection_scores",
                    "bilateral.selection_score",  # no warm start, no closed-loop selection here
                    "bilateral.conditions"}  # and every condition (no --where)
    if meta["bilateral.training"] != "autoregressive":
        not_selected.add("bilateral.ar_feedback")  # what an AR rollout fed back
    else:
        assert meta["bilateral.ar_feedback"] == "all"  # the paper's AR unless asked otherwise
    expected_keys = set(contract.REQUIRED_KEYS) | set(contract.OPTIONAL_RUNTIME_KEYS) | set(contract.INFORMATIVE_KEYS)
    assert expected_keys - not_selected == set(meta)
    assert meta["bilateral.selection"] == "validation-loss" and meta["bilateral.prime_steps"] == "0"
    assert all(isinstance(v, str) for v in meta.values())
    kind = meta["bilateral.kind"]
    assert meta["bilateral.contract"] == "1"
    assert meta["bilateral.task"] == "drawing"
    assert meta["bilateral.step_period_s"] == "0.02"
    assert meta["bilateral.ar_reset_steps"] == ("10" if meta["bilateral.training"] == "autoregressive" else "0")
    assert (meta["bilateral.layers"], meta["bilateral.units"]) == (str(LAYERS), str(UNITS))
    assert meta["bilateral.epochs"] == "2" and meta["bilateral.seed"] == "3"
    expected_in = {"s2s": contract.SLAVE, "s2m": contract.SLAVE, "sm2sm": contract.SLAVE + contract.MASTER}[kind]
    expected_out = {"s2s": contract.SLAVE, "s2m": contract.MASTER, "sm2sm": contract.SLAVE + contract.MASTER}[kind]
    assert meta["bilateral.input_layout"].split(",") == list(expected_in)
    assert meta["bilateral.output_layout"].split(",") == list(expected_out)
    unit = {"theta": "rad", "dtheta": "rad/s", "tau": "N*m"}
    assert meta["bilateral.input_units"].split(",") == [unit[n.split("_")[0]] for n in expected_in]
    assert meta["bilateral.output_units"].split(",") == [unit[n.split("_")[0]] for n in expected_out]

    # Ranges: floats, one per value, the min/max over the training trials only.
    train = np.concatenate([t.values for t in load_dataset([dataset]).train])
    for side, layout in (("input", expected_in), ("output", expected_out)):
        for bound, reduce in (("min", np.min), ("max", np.max)):
            parsed = [float(v) for v in meta[f"bilateral.{side}_{bound}"].split(",")]
            truth = reduce(train[:, [contract.VALUES.index(n) for n in layout]], axis=0)
            np.testing.assert_allclose(parsed, truth, rtol=1e-8)

    shapes = {v.name: [d.dim_value for d in v.type.tensor_type.shape.dim] for v in [*model.graph.input, *model.graph.output]}
    assert [v.name for v in model.graph.input] == ["state_in", "h_in", "c_in"]
    assert [v.name for v in model.graph.output] == ["state_out", "h_out", "c_out"]
    assert shapes["state_in"] == [1, len(expected_in)] and shapes["state_out"] == [1, len(expected_out)]
    for name in ("h_in", "c_in", "h_out", "c_out"):
        assert shapes[name] == [LAYERS, 1, UNITS]
    assert "LSTM" in {node.op_type for node in model.graph.node}
    assert float(meta["bilateral.export_max_abs_diff"]) <= 1e-5
    contract.check_file(exported)


def test_onnxruntime_rollout_matches_pytorch(exported: Path, dataset: Path) -> None:
    checkpoint = load_checkpoint(exported.with_suffix(".ckpt.pt"))
    policy = policy_from_checkpoint(checkpoint)
    meta = contract.check_file(exported)
    low = np.array(contract.parse_floats(meta["bilateral.input_min"]))
    high = np.array(contract.parse_floats(meta["bilateral.input_max"]))
    trial = load_dataset([dataset]).validation[0].values[::20]
    columns = [contract.VALUES.index(n) for n in meta["bilateral.input_layout"].split(",")]
    inputs = ((trial[:, columns] - low) / np.where(high > low, high - low, 1.0)).astype(np.float32)
    assert len(inputs) >= 50
    session = onnxruntime.InferenceSession(str(exported), providers=["CPUExecutionProvider"])
    h = c = np.zeros((LAYERS, 1, UNITS), np.float32)
    outputs = []
    for state in inputs:
        out, h, c = session.run(None, {"state_in": state[None], "h_in": h, "c_in": c})
        outputs.append(out[0])
    with torch.no_grad():
        expected = policy(torch.from_numpy(inputs)[:, None])[:, 0].numpy()
    assert np.abs(np.stack(outputs) - expected).max() <= 1e-5


def test_inspect_prints_the_contract(exported: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["inspect", str(exported)]) == 0
    printed = capsys.readouterr().out
    assert "conforms to the model contract 1" in printed
    assert "theta_s1" in printed and "rad/s" in printed and "[3, 1, 8]" in printed


def test_checker_names_what_breaks_the_contract(exported: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    model = onnx.load(str(exported))
    kept = [p for p in model.metadata_props if p.key != "bilateral.units"]
    del model.metadata_props[:]
    model.metadata_props.extend(kept)
    broken = tmp_path / "broken.onnx"
    onnx.save(model, str(broken))
    assert main(["inspect", str(broken)]) == 2
    assert "missing metadata key 'bilateral.units'" in capsys.readouterr().err
    with pytest.raises(contract.ContractError, match="input_layout for s2s"):
        meta = contract.check_file(exported) | {"bilateral.kind": "s2s", "bilateral.training": "teacher-forcing",
                                                "bilateral.ar_reset_steps": "0",
                                                "bilateral.input_layout": ",".join(contract.MASTER)}
        contract.check_metadata(meta, "edited")
