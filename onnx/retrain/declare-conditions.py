"""Adds `bilateral.conditions` to a per-letter model exported before the trainer wrote it
(onnx/CONTRACT.md): `python declare-conditions.py MODEL.onnx letter=A`. The weights and
every other key stay; the whole contract is checked after."""

import sys
from pathlib import Path

import onnx

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bilateral_train import contract  # noqa: E402

path, conditions = Path(sys.argv[1]), sys.argv[2]
model = onnx.load(str(path))
props = {p.key: p for p in model.metadata_props}
if "bilateral.conditions" in props:
    props["bilateral.conditions"].value = conditions
else:
    model.metadata_props.add(key="bilateral.conditions", value=conditions)
onnx.save(model, str(path))
meta = contract.check_file(path)
print(f"{path}: bilateral.conditions = {meta['bilateral.conditions']}")
