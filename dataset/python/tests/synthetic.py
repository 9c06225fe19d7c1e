"""Synthetic set folders in the recorder's format (index.json, schema.json, trial-NNN/).

The field list mirrors ``dataset/src/records.rs`` (``bilateral.dataset/2``): the same names,
order, dtypes, units and roles, with values that are physically plausible (joint angles of a
few tenths of a radian moving at about 1 Hz, the master leading the slave, torques below
1 N·m) and distinct per trial and per row, so a swapped episode or an off-by-one row shows.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

CONTROL_RATE_HZ = 1000

ROLES = {
    "index": "the row's key: the 1 ms control cycle",
    "time": "time since the start of the trial",
    "observation": "the slave's (follower's) response values θ, θ̇, τ",
    "action": "the master's (leader's) response values θ, θ̇, τ",
    "command": "the slave's command applied this cycle",
    "prediction": "the model's newest 20 ms prediction and the count of predictions taken",
    "motor": "motor torques sent this cycle",
    "ground_truth": "simulator ground truth (NaN, or 0 for the integer flags, with hardware)",
    "condition": "the trial's environment condition, repeated per row",
    "status": "control mode and fault bits",
}


def _joint_fields(prefix: str, role: str) -> list[tuple[str, str, str, str]]:
    """θ, θ̇, τ of three joints, in the recorder's order."""
    fields = []
    for quantity, unit in (("theta", "rad"), ("dtheta", "rad/s"), ("tau", "N·m")):
        fields += [(f"{quantity}_{prefix}{j}", "<f8", unit, role) for j in (1, 2, 3)]
    return fields


def _xyz(prefix: str, unit: str) -> list[tuple[str, str, str, str]]:
    return [(f"{prefix}_{a}", "<f8", unit, "ground_truth") for a in "xyz"]


FIELDS: list[tuple[str, str, str, str]] = [
    ("cycle", "<u8", "", "index"),
    ("time_s", "<f8", "s", "time"),
    *_joint_fields("s", "observation"),
    *_joint_fields("m", "action"),
    *[(f"motor_{r}{j}", "<f8", "N·m", "motor") for r in "sm" for j in (1, 2, 3)],
    *_xyz("f_op", "N"),
    *_xyz("f_env", "N"),
    *_xyz("tip_s", "m"),
    *_xyz("tip_m", "m"),
    *_xyz("plan", "m"),
    ("f_paper", "<f8", "N", "ground_truth"),
    ("paper_height_m", "<f8", "m", "condition"),
    ("inclination_deg", "<f8", "deg", "condition"),
    ("line_shift_m", "<f8", "m", "condition"),
    ("mode", "<u4", "", "status"),
    ("faults", "<u4", "", "status"),
    ("marking", "<u4", "", "ground_truth"),
    ("plan_segment", "<u4", "", "ground_truth"),
    *_joint_fields("cmd", "command"),
    *_joint_fields("pred", "prediction"),
    ("model_steps", "<u8", "", "prediction"),
]
BASE_FIELDS = 49  # fields of bilateral.dataset/1; the rest were appended in version 2

DTYPE = np.dtype([(name, dtype) for name, dtype, _, _ in FIELDS])
OBSERVATION = [f[0] for f in FIELDS if f[3] == "observation"]
ACTION = [f[0] for f in FIELDS if f[3] == "action"]
COMMAND = [f[0] for f in FIELDS if f[3] == "command"]


def schema() -> dict:
    """A schema.json in the Rust side's format."""
    return {
        "schema": "bilateral.dataset/2",
        "control_rate_hz": CONTROL_RATE_HZ,
        "model_rate_hz": 50,
        "robots": {"master": "the leader", "slave": "the follower"},
        "roles": ROLES,
        "files": {
            "samples.npy": {
                "rows": "one per 1 ms control cycle, gap-free",
                "fields": [
                    {
                        "name": name,
                        "dtype": dtype,
                        "unit": unit,
                        "role": role,
                        "description": f"{name} ({role}), {unit or 'no unit'}.",
                        "since_version": 1 if i < BASE_FIELDS else 2,
                    }
                    for i, (name, dtype, unit, role) in enumerate(FIELDS)
                ],
            },
            "trace.npy": {
                "rows": "one per marking cycle",
                "fields": [
                    {
                        "name": "cycle",
                        "dtype": "<u8",
                        "unit": "",
                        "role": "index",
                        "description": "Control cycle.",
                    },
                    {
                        "name": "x_m",
                        "dtype": "<f8",
                        "unit": "m",
                        "role": "ground_truth",
                        "description": "Tool-tip x.",
                    },
                ],
            },
        },
    }


def samples(trial: int, rows: int, autonomous: bool, hardware: bool = False) -> np.ndarray:
    """One trial's records; every value depends on the trial and the row."""
    a = np.zeros(rows, dtype=DTYPE)
    cycle = np.arange(rows, dtype=np.uint64)
    t = cycle / CONTROL_RATE_HZ
    a["cycle"], a["time_s"] = cycle, t
    lead = 0.035  # the master leads the slave by 35 ms
    for j in (1, 2, 3):
        phase = 0.7 * j + 0.3 * trial
        base = 0.2 * j + 0.01 * trial
        for who, shift in (("s", 0.0), ("m", lead)):
            w = 2 * np.pi * (0.8 + 0.05 * j)
            a[f"theta_{who}{j}"] = base + 0.1 * np.sin(w * (t + shift) + phase)
            a[f"dtheta_{who}{j}"] = 0.1 * w * np.cos(w * (t + shift) + phase)
        a[f"tau_s{j}"] = -0.05 * j * np.sin(3 * t + phase) - 0.001 * trial
        a[f"tau_m{j}"] = 0.05 * j * np.sin(3 * t + phase) + 0.001 * trial
        a[f"motor_s{j}"] = 0.08 * j + 0.01 * np.cos(5 * t)
        a[f"motor_m{j}"] = -0.08 * j + 0.01 * np.cos(5 * t)
    for q in ("theta", "dtheta", "tau"):
        for j in (1, 2, 3):
            if autonomous:
                held = a[f"{q}_s{j}"][(np.arange(rows) // 20) * 20]  # held for 20 ms
                a[f"{q}_cmd{j}"] = held + 0.002
                a[f"{q}_pred{j}"] = held + 0.001
            else:
                a[f"{q}_cmd{j}"] = a[f"{q}_m{j}"]
                a[f"{q}_pred{j}"] = np.nan
    a["model_steps"] = (np.arange(rows) // 20 + 1) if autonomous else 0
    if autonomous:
        for q in ("theta", "dtheta", "tau"):
            for j in (1, 2, 3):
                a[f"{q}_m{j}"] = a[f"{q}_m{j}"][0]  # the master rests in autonomous runs
    contact = (t > 0.05).astype(np.float64)
    a["f_op_x"], a["f_op_y"], a["f_op_z"] = 0.3 * np.sin(t), 0.1, -0.5 * contact
    a["f_env_x"], a["f_env_y"], a["f_env_z"] = 0.0, -0.02 * contact, 0.9 * contact
    a["tip_s_x"], a["tip_s_y"], a["tip_s_z"] = -0.03 + 0.02 * t, 0.14, 0.062 - 0.001 * contact
    a["tip_m_x"], a["tip_m_y"], a["tip_m_z"] = -0.03 + 0.02 * (t + lead), 0.14, 0.062
    a["plan_x"], a["plan_y"], a["plan_z"] = -0.03 + 0.02 * (t + 0.1), 0.14, 0.06
    a["f_paper"] = 0.9 * contact
    a["marking"] = contact.astype(np.uint32)
    a["plan_segment"] = (t > 0.1).astype(np.uint32)
    a["paper_height_m"] = 0.05
    a["inclination_deg"] = 20.0 * (trial % 3)
    a["line_shift_m"] = 0.0
    if hardware:
        for name, _, _, role in FIELDS:
            if role == "ground_truth":
                a[name] = 0 if a.dtype[name].kind == "u" else np.nan
    return a


def make_set(
    root: Path,
    name: str = "set",
    trials: int = 3,
    rows: int = 401,
    autonomous: bool = False,
    lost: tuple[int, ...] = (),
    hardware: bool = False,
    task: str = "drawing",
) -> Path:
    """Writes a set folder and returns its path; ``lost`` trials are listed without folders."""
    set_dir = root / name
    set_dir.mkdir(parents=True)
    entries = []
    for i in range(trials):
        trial = f"trial-{i:03d}"
        entry = {
            "trial": trial,
            "condition": f"inclination={20 * (i % 3)},line=B",
            "seed": 1 + i,
            "success": i % 2 == 0,
        }
        if i in lost:
            entry["lost"] = "the simulator exited with signal 9"
        else:
            (set_dir / trial).mkdir()
            np.save(set_dir / trial / "samples.npy", samples(i, rows, autonomous, hardware))
            (set_dir / trial / "summary.json").write_text(json.dumps({"task": task}))
        entries.append(entry)
    index = {"task": task, "clock": "lockstep", "trials": entries}
    if autonomous:
        index["model"] = {
            "path": "onnx/models/drawing-sm2sm-ar.onnx",
            "contract": "sm2sm",
            "interpolate": False,
            "conditions": [],
        }
    (set_dir / "index.json").write_text(json.dumps(index, indent=2))
    (set_dir / "schema.json").write_text(json.dumps(schema(), indent=2, ensure_ascii=False))
    return set_dir
