"""stroke-force: the 4ch law's terms along the first stroke before the lift, as tip forces, on
hand-made trials whose push is known; and the law's gains agree with the Rust parameters."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from bilateral_train import stroke_force
from bilateral_train.cli import main
from bilateral_train.kinematics import jacobian

POSE = np.array([0.01, 0.08, 0.25])  # a writing posture, rad
ALONG = np.array([0.0, -1.0, 0.0])  # the stroke runs down −y
PARAMS = Path(__file__).resolve().parents[2] / "shared" / "src" / "params.rs"


def write_trial(folder: Path, push_n: float, reaction_n: float, speed_m_s: float, person_push_n: float = 0.0) -> None:
    """A 0.6 s stroke whose slave tip moves along −y at `speed_m_s`, the command held at POSE
    (no position error: the slave's angles are POSE too), the commanded push and the slave's
    reaction `push_n` and `reaction_n` along the stroke; the master at POSE too, the person
    pushing it with `person_push_n` along the stroke."""
    n = 1000
    fields = [f"{p}{j}" for p in ("theta_s", "dtheta_s", "tau_s", "theta_cmd", "dtheta_cmd", "tau_cmd",
                                  "theta_m", "dtheta_m", "tau_m")
              for j in (1, 2, 3)] + ["tip_s_x", "tip_s_y", "paper_height_m"]
    samples = np.zeros(n, dtype=[(name, "<f8") for name in fields] + [("marking", "u1")])
    jt = jacobian(POSE).T
    tau_cmd, tau_s = -jt @ (push_n * ALONG), jt @ (reaction_n * ALONG)
    tau_m = -jt @ (person_push_n * ALONG)
    for j in range(3):
        samples[f"theta_s{j + 1}"] = samples[f"theta_cmd{j + 1}"] = samples[f"theta_m{j + 1}"] = POSE[j]
        samples[f"tau_cmd{j + 1}"], samples[f"tau_s{j + 1}"], samples[f"tau_m{j + 1}"] = tau_cmd[j], tau_s[j], tau_m[j]
    samples["tip_s_y"] = 0.2 - speed_m_s * np.arange(n) / 1000.0
    samples["marking"][100:700] = 1
    samples["paper_height_m"] = 0.055
    folder.mkdir(parents=True)
    np.save(folder / "samples.npy", samples)


def test_the_force_term_brakes_when_the_push_falls_below_the_reaction(tmp_path: Path) -> None:
    write_trial(tmp_path / "person", push_n=0.07, reaction_n=0.12, speed_m_s=0.005)
    write_trial(tmp_path / "model", push_n=0.14, reaction_n=0.12, speed_m_s=0.040)
    person = stroke_force.stroke_force(tmp_path / "person")
    model = stroke_force.stroke_force(tmp_path / "model")
    for row in person["rows"]:
        slave, command, push, position, force = row
        assert slave == pytest.approx(5.0) and command == pytest.approx(0.0, abs=1e-9)
        assert push == pytest.approx(0.07) and position == pytest.approx(0.0, abs=1e-12)
        assert force == pytest.approx(-0.025)  # −(Kf/2)(τcmd + τs): (0.07 − 0.12) / 2
    assert all(row[4] == pytest.approx(0.01) and row[0] == pytest.approx(40.0) for row in model["rows"])


def test_the_report_and_what_is_not_a_trial(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    write_trial(tmp_path / "eval" / "m" / "trial-000", 0.14, 0.12, 0.04)
    assert main(["stroke-force", str(tmp_path / "eval")]) == 0
    out = capsys.readouterr().out
    assert "paper at 55 mm, 1 trials" in out and "  150 ms" in out and "+0.010" in out
    (tmp_path / "bad").mkdir()
    np.save(tmp_path / "bad" / "samples.npy", np.zeros(3, dtype=[("time_s", "<f8")]))
    assert main(["stroke-force", str(tmp_path / "bad")]) == 2
    assert "no theta_s1" in capsys.readouterr().err


def test_the_gains_are_the_controllers() -> None:
    text = PARAMS.read_text()
    gains = re.search(r"kp: ([\d.]+),\s*kd: ([\d.]+),\s*kf: ([\d.]+),", text)
    inertia = re.search(r"inertia_kgm2: \[([^\]]+)\]", text)
    assert gains and inertia, f"{PARAMS}: Table I not found"
    assert [float(g) for g in gains.groups()] == [stroke_force.KP_PER_S2, stroke_force.KD_PER_S, stroke_force.KF]
    assert [float(v) for v in inertia.group(1).split(",")] == list(stroke_force.INERTIA_KGM2)


def test_offline_the_models_push_beside_the_persons(dataset: Path, tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    from bilateral_train.diagnose import OfflineRuntime
    from test_training import train
    model = tmp_path / "sm2sm.onnx"
    assert train(dataset, model, "sm2sm", "teacher-forcing", 1) == 0
    write_trial(tmp_path / "demo" / "trial-000", 0.0, 0.12, 0.005, person_push_n=0.08)
    (result,) = stroke_force.offline_push(model, [tmp_path / "demo" / "trial-000"])
    assert [round(person, 6) for person, _ in result["rows"]] == [0.08] * len(stroke_force.BEFORE_LIFT_MS)
    # The model's column is its own prediction of the master torque at that step, as the runtime makes it.
    from bilateral_train.dataset import load_samples
    sequence = load_samples(tmp_path / "demo" / "trial-000" / "samples.npy")[::20]
    step = (699 - 150) // 20
    tau = OfflineRuntime(model).run(sequence, step)[step - 1, 15:18]
    expected = (np.linalg.inv(jacobian(POSE).T) @ -tau)[:2] @ ALONG[:2]
    assert result["rows"][stroke_force.BEFORE_LIFT_MS.index(150)][1] == pytest.approx(expected)
    assert main(["stroke-force", "--model", str(model), str(tmp_path / "demo")]) == 0
    assert "the person's push" in capsys.readouterr().out
    s2s = tmp_path / "s2s.onnx"
    assert train(dataset, s2s, "s2s", "teacher-forcing", 1) == 0
    assert main(["stroke-force", "--model", str(s2s), str(tmp_path / "demo")]) == 2
    assert "predicts no master torque" in capsys.readouterr().err
