"""`python -m bilateral_train stroke-force FOLDER…`: what stops the slave at the end of a trial's
first stroke, read through the 4ch law the controller runs (shared/src/control/bilateral.rs):
at fixed times before the pen lifts, along the stroke, the slave's speed, the speed of its
position command, the commanded push, and the law's terms as tip forces (N) through the
slave's Jacobian: the position and velocity terms (J/2)(Kp·Δθ + Kd·Δθ̇) and the force term
−(Kf/2)(τcmd + τs).

The command is `theta_cmd`/`dtheta_cmd`/`tau_cmd` (the model's virtual master in an
autonomous trial) or the master's response in a demonstration. In letter A's demonstrations
the force term stops the leg (the person's push falls below the slave's reaction) while the
position terms stay near zero; the shipped A model's position command stops in time but its
push stays up, and the slave slides on past its foot (retrain/README.md, twenty-second
sitting).

With `--model M.onnx` on demonstrations instead: the model fed the demonstration offline (as
`first-command` runs it: the recorded slave, its own virtual master, the declared priming),
its predicted push beside the person's at the same times before the person's lift; whether
the model's push is the closed loop's doing or already in its fit."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .contract import RECORDS_PER_STEP, VALUES
from .dataset import load_samples, pen_down_runs
from .kinematics import jacobian, tip
from .stroke_ends import MIN_STROKE_SAMPLES, by_paper_height

# The paper's Table I as shared/src/params.rs has it (ControlGains::TABLE_I and
# PlantParams::TABLE_I.inertia_kgm2); tests/test_stroke_force.py checks they agree.
KP_PER_S2, KD_PER_S, KF = 121.0, 22.0, 1.0
INERTIA_KGM2 = np.array([2.55e-3, 4.30e-3, 1.12e-3])
BEFORE_LIFT_MS = (300, 200, 150, 100, 50, 0)
# Speeds over ±5 ms (1 ms records): the recorded tips are not smooth enough to difference by one.
HALF_SPAN = 5
COLUMNS = ("slave speed, mm/s", "command speed, mm/s", "push −τcmd, N", "Kp + Kd terms, N", "Kf term, N")


class StrokeForceError(ValueError):
    """A samples.npy without the fields the law is read from, or without a long enough stroke."""


def _joints(samples: np.ndarray, prefix: str) -> np.ndarray:
    return np.stack([samples[f"{prefix}{j}"] for j in (1, 2, 3)], axis=1)


def stroke_force(trial: Path, before_ms: Sequence[int] = BEFORE_LIFT_MS) -> dict[str, Any]:
    """The first stroke of `trial`: one row of COLUMNS per time in `before_ms` before the lift."""
    samples = np.load(trial / "samples.npy")
    names = samples.dtype.names or ()
    command = "cmd" if "theta_cmd1" in names else "m"
    needed = [f"{p}{j}" for p in ("theta_s", "dtheta_s", "tau_s", f"theta_{command}", f"dtheta_{command}",
                                  f"tau_{command}") for j in (1, 2, 3)] + ["tip_s_x", "tip_s_y", "marking",
                                                                           "paper_height_m"]
    missing = [n for n in needed if n not in names]
    if missing:
        raise StrokeForceError(f"{trial / 'samples.npy'}: no {', '.join(missing)} (not a recorded trial?)")
    runs = pen_down_runs(samples["marking"], MIN_STROKE_SAMPLES)
    if not runs:
        raise StrokeForceError(f"{trial / 'samples.npy'}: no stroke")
    first, end = runs[0]
    last = end - 1
    earliest = last - max(before_ms)
    if earliest - HALF_SPAN < first or last + HALF_SPAN >= len(samples):
        raise StrokeForceError(f"{trial / 'samples.npy'}: the first stroke is shorter than {max(before_ms)} ms")
    theta_s, dtheta_s, tau_s = (_joints(samples, p) for p in ("theta_s", "dtheta_s", "tau_s"))
    theta_c, dtheta_c, tau_c = (_joints(samples, f"{p}_{command}") for p in ("theta", "dtheta", "tau"))
    ink = np.stack([samples["tip_s_x"], samples["tip_s_y"]], axis=1)
    along = ink[last] - ink[first]
    along /= np.linalg.norm(along)
    command_tip = tip(theta_c)[:, :2]
    rows = []
    for ms in before_ms:
        k = last - ms
        to_tip = np.linalg.inv(jacobian(theta_s[k]).T)  # joint torques → the tip force that makes them

        def force(torque: np.ndarray) -> float:
            return float((to_tip @ torque)[:2] @ along)

        def speed(path: np.ndarray) -> float:
            return float((path[k + HALF_SPAN] - path[k - HALF_SPAN]) @ along / (2 * HALF_SPAN * 1e-3))

        position = 0.5 * INERTIA_KGM2 * (KP_PER_S2 * (theta_c[k] - theta_s[k]) + KD_PER_S * (dtheta_c[k] - dtheta_s[k]))
        rows.append((speed(ink) * 1e3, speed(command_tip) * 1e3, force(-tau_c[k]), force(position),
                     force(-0.5 * KF * (tau_c[k] + tau_s[k]))))
    return {"trial": str(trial), "command": command, "paper_height_m": float(samples["paper_height_m"][0]),
            "before_ms": list(before_ms), "rows": rows}


def offline_push(model: Path, trials: Sequence[Path], before_ms: Sequence[int] = BEFORE_LIFT_MS) -> list[dict[str, Any]]:
    """Per demonstration trial: the person's push (−τm) and the sm2sm/s2m `model`'s predicted
    push, offline, along the first stroke at `before_ms` before the lift (rows of two, N)."""
    from .diagnose import OfflineRuntime
    runtime = OfflineRuntime(model)
    if runtime.kind == "s2s":
        raise StrokeForceError(f"{model}: an s2s model predicts no master torque, so no push")
    tau = slice(15, 18) if runtime.kind == "sm2sm" else slice(6, 9)  # the master's τ in its outputs
    theta_s = [VALUES.index(f"theta_s{j}") for j in (1, 2, 3)]
    tau_m = [VALUES.index(f"tau_m{j}") for j in (1, 2, 3)]
    results = []
    for trial in trials:
        samples = np.load(trial / "samples.npy")
        values = load_samples(trial / "samples.npy")
        runs = pen_down_runs(samples["marking"], MIN_STROKE_SAMPLES)
        if not runs:
            raise StrokeForceError(f"{trial / 'samples.npy'}: no stroke")
        first, end = runs[0]
        last = end - 1
        ink = np.stack([samples["tip_s_x"], samples["tip_s_y"]], axis=1)
        along = (ink[last] - ink[first]) / np.linalg.norm(ink[last] - ink[first])
        sequence = values[::RECORDS_PER_STEP]
        steps = [(last - ms) // RECORDS_PER_STEP for ms in before_ms]
        if min(steps) < 1:
            raise StrokeForceError(f"{trial / 'samples.npy'}: the first stroke ends too early")
        predicted = runtime.run(sequence, max(steps))  # predicted[k - 1] is the state of step k
        rows = []
        for k in steps:
            to_tip = np.linalg.inv(jacobian(sequence[k, theta_s]).T)
            rows.append((float((to_tip @ -sequence[k, tau_m])[:2] @ along),
                         float((to_tip @ -predicted[k - 1, tau])[:2] @ along)))
        results.append({"trial": str(trial), "paper_height_m": float(samples["paper_height_m"][0]),
                        "before_ms": list(before_ms), "rows": rows})
    return results


def offline_report(model: Path, trials: Sequence[dict[str, Any]]) -> str:
    lines = [f"{model}: the push along the first stroke before the person lifts, offline (means; N)"]
    for height, group in by_paper_height(trials):
        lines.append(f"  paper at {height:g} mm, {len(group)} trials")
        lines.append("    before the lift | the person's push −τm | the model's push")
        mean = np.mean([t["rows"] for t in group], axis=0)
        for ms, (person, predicted) in zip(group[0]["before_ms"], mean):
            lines.append(f"    {ms:>4} ms         | {person:+8.3f} | {predicted:+8.3f}")
    return "\n".join(lines)


def report(trials: Sequence[dict[str, Any]]) -> str:
    lines = ["the first stroke before the pen lifts, along it (means over the trials; tip forces through the "
             "slave's Jacobian; command: the model's virtual master, or the master in a demonstration)"]
    for height, group in by_paper_height(trials):
        lines.append(f"  paper at {height:g} mm, {len(group)} trials")
        lines.append("    before the lift | " + " | ".join(COLUMNS))
        mean = np.mean([t["rows"] for t in group], axis=0)
        for ms, row in zip(group[0]["before_ms"], mean):
            lines.append(f"    {ms:>4} ms         | " + " | ".join(f"{v:+8.3f}" for v in row))
    return "\n".join(lines)
