"""The model contract (onnx/CONTRACT.md, version 1): names, layouts, units and its checker.

Everything the training, the export and `inspect` know about the contract lives here, so the
document and the code can be compared in one place.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import onnx

CONTRACT_VERSION = "1"
STEP_PERIOD_S = 0.02
RECORDS_PER_STEP = 20  # 1 ms records per 20 ms model step
DEFAULT_AR_RESET_STEPS = 10
# bilateral.prime_steps: the runtime feeds a trial's first input this many times before the
# step whose output is the first command (CONTRACT.md, "Priming"). At most 1 s of steps, so the
# first 20 ms tick (P + 1 model steps) stays within its period on the runtime's hardware.
MAX_PRIME_STEPS = 50

KINDS = ("s2s", "s2m", "sm2sm")
TRAININGS = ("teacher-forcing", "autoregressive")
TASKS = ("drawing", "erasing", "writing")

SLAVE = tuple(f"{q}_s{j}" for q in ("theta", "dtheta", "tau") for j in (1, 2, 3))
MASTER = tuple(f"{q}_m{j}" for q in ("theta", "dtheta", "tau") for j in (1, 2, 3))
# The 18 recorded values, in the order the dataset code keeps them (slave then master).
VALUES = SLAVE + MASTER

INPUT_NAMES = ("state_in", "h_in", "c_in")
OUTPUT_NAMES = ("state_out", "h_out", "c_out")

REQUIRED_KEYS = (
    "bilateral.contract",
    "bilateral.kind",
    "bilateral.training",
    "bilateral.ar_reset_steps",
    "bilateral.task",
    "bilateral.layers",
    "bilateral.units",
    "bilateral.step_period_s",
    "bilateral.input_layout",
    "bilateral.output_layout",
    "bilateral.input_units",
    "bilateral.output_units",
    "bilateral.input_min",
    "bilateral.input_max",
    "bilateral.output_min",
    "bilateral.output_max",
    "bilateral.epochs",
    "bilateral.dataset",
    "bilateral.seed",
)
# Optional keys the runtime reads; absent means the default (bilateral.prime_steps: 0;
# bilateral.conditions: every condition of the task).
OPTIONAL_RUNTIME_KEYS = ("bilateral.prime_steps", "bilateral.conditions")
# Written by this package on top of the required keys; informative, the runtime needs none
# (bilateral.init_from only for a warm-started run; the selection_* keys only where the run
# selected in closed loop).
INFORMATIVE_KEYS = (
    "bilateral.best_epoch",
    "bilateral.val_loss",
    "bilateral.export_max_abs_diff",
    "bilateral.init_from",
    "bilateral.selection",
    "bilateral.selection_split",
    "bilateral.selection_scores",
    "bilateral.selection_score",
    "bilateral.ar_feedback",
)


class ContractError(ValueError):
    """An ONNX file, or metadata about to be written, that breaks the contract."""


def input_layout(kind: str) -> tuple[str, ...]:
    return SLAVE + MASTER if kind == "sm2sm" else SLAVE


def output_layout(kind: str) -> tuple[str, ...]:
    return {"s2s": SLAVE, "s2m": MASTER, "sm2sm": SLAVE + MASTER}[kind]


def unit_of(value: str) -> str:
    if value.startswith("dtheta_"):
        return "rad/s"
    if value.startswith("theta_"):
        return "rad"
    if value.startswith("tau_"):
        return "N*m"
    raise ContractError(f"no unit known for value {value!r}")


def format_floats(values: Sequence[float]) -> str:
    return ",".join(f"{v:.9g}" for v in values)


def parse_floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",")]


def check_metadata(meta: Mapping[str, str], source: str) -> None:
    """Raises ContractError listing every problem of `meta` (keys, layouts, units, ranges)."""
    problems: list[str] = []
    missing = [k for k in REQUIRED_KEYS if k not in meta]
    problems += [f"missing metadata key {k!r}" for k in missing]
    if missing:
        raise ContractError(f"{source}: " + "; ".join(problems))

    def expect(key: str, allowed: Sequence[str]) -> None:
        if meta[key] not in allowed:
            problems.append(f"{key} = {meta[key]!r}, expected one of {list(allowed)}")

    def expect_int(key: str) -> int | None:
        try:
            return int(meta[key])
        except ValueError:
            problems.append(f"{key} = {meta[key]!r} is not an integer")
            return None

    expect("bilateral.contract", [CONTRACT_VERSION])
    expect("bilateral.kind", KINDS)
    expect("bilateral.training", TRAININGS)
    expect("bilateral.task", TASKS)
    for key in ("bilateral.layers", "bilateral.units", "bilateral.epochs", "bilateral.seed"):
        expect_int(key)
    reset = expect_int("bilateral.ar_reset_steps")
    if reset is not None:
        if meta["bilateral.training"] == "teacher-forcing" and reset != 0:
            problems.append(f"bilateral.ar_reset_steps = {reset} for teacher forcing, expected 0")
        if meta["bilateral.training"] == "autoregressive" and reset < 1:
            problems.append(f"bilateral.ar_reset_steps = {reset} for autoregressive, expected >= 1")
    if "bilateral.conditions" in meta:
        for pair in meta["bilateral.conditions"].split(","):
            key, _, value = pair.partition("=")
            if not key.strip() or not value.strip():
                problems.append(f"bilateral.conditions: {pair!r} is not key=value")
    if "bilateral.prime_steps" in meta:
        prime = expect_int("bilateral.prime_steps")
        if prime is not None and not 0 <= prime <= MAX_PRIME_STEPS:
            problems.append(f"bilateral.prime_steps = {prime}, expected 0 … {MAX_PRIME_STEPS}")
    if meta["bilateral.kind"] == "s2m" and meta["bilateral.training"] == "autoregressive":
        problems.append("s2m cannot be autoregressive (its input is not its output)")
    try:
        if float(meta["bilateral.step_period_s"]) != STEP_PERIOD_S:
            problems.append(f"bilateral.step_period_s = {meta['bilateral.step_period_s']!r}")
    except ValueError:
        problems.append(f"bilateral.step_period_s = {meta['bilateral.step_period_s']!r}")

    kind = meta["bilateral.kind"]
    for side, layout in (("input", input_layout), ("output", output_layout)):
        names = meta[f"bilateral.{side}_layout"].split(",")
        if kind in KINDS and tuple(names) != layout(kind):
            problems.append(f"bilateral.{side}_layout for {kind} must be {','.join(layout(kind))}")
        units = meta[f"bilateral.{side}_units"].split(",")
        try:
            if units != [unit_of(n) for n in names]:
                problems.append(f"bilateral.{side}_units do not match bilateral.{side}_layout")
        except ContractError as error:
            problems.append(f"bilateral.{side}_layout: {error}")
        ranges: dict[str, list[float]] = {}
        for bound in ("min", "max"):
            key = f"bilateral.{side}_{bound}"
            try:
                ranges[bound] = parse_floats(meta[key])
            except ValueError:
                problems.append(f"{key} is not a comma-separated list of floats")
                continue
            if len(ranges[bound]) != len(names):
                problems.append(f"{key} has {len(ranges[bound])} values, layout {len(names)}")
        if len(ranges) == 2 and len(ranges["min"]) == len(ranges["max"]):
            if any(lo > hi for lo, hi in zip(ranges["min"], ranges["max"])):
                problems.append(f"bilateral.{side}_min exceeds bilateral.{side}_max")
    if problems:
        raise ContractError(f"{source}: " + "; ".join(problems))


def _shape(value: onnx.ValueInfoProto) -> list[int | str]:
    return [d.dim_param or d.dim_value for d in value.type.tensor_type.shape.dim]


def check_model(model: onnx.ModelProto, source: str) -> dict[str, str]:
    """Checks graph and metadata against the contract; returns the metadata."""
    meta = {p.key: p.value for p in model.metadata_props}
    check_metadata(meta, source)
    problems: list[str] = []
    graph_inputs = [i for i in model.graph.input if i.name not in {t.name for t in model.graph.initializer}]
    for role, expected, actual in (
        ("inputs", INPUT_NAMES, graph_inputs),
        ("outputs", OUTPUT_NAMES, list(model.graph.output)),
    ):
        names = tuple(v.name for v in actual)
        if names != expected:
            problems.append(f"graph {role} are {list(names)}, expected {list(expected)}")
            continue
        for value in actual:
            if value.type.tensor_type.elem_type != onnx.TensorProto.FLOAT:
                problems.append(f"{value.name} is not float32")
    if problems:
        raise ContractError(f"{source}: " + "; ".join(problems))

    layers, units = int(meta["bilateral.layers"]), int(meta["bilateral.units"])
    n_in = len(meta["bilateral.input_layout"].split(","))
    n_out = len(meta["bilateral.output_layout"].split(","))
    expected_shapes = {
        "state_in": [1, n_in],
        "state_out": [1, n_out],
        **{name: [layers, 1, units] for name in ("h_in", "c_in", "h_out", "c_out")},
    }
    for value in [*graph_inputs, *model.graph.output]:
        if _shape(value) != expected_shapes[value.name]:
            problems.append(
                f"{value.name} has shape {_shape(value)}, metadata says {expected_shapes[value.name]}"
            )
    if problems:
        raise ContractError(f"{source}: " + "; ".join(problems))
    return meta


def check_file(path: Path) -> dict[str, str]:
    try:
        model = onnx.load(str(path))
    except Exception as error:  # onnx raises assorted types for unreadable files
        raise ContractError(f"{path}: not a readable ONNX file ({error})") from error
    return check_model(model, str(path))
