"""Training on the synthetic demonstrations: both modes learn, S2M+AR is refused, and a
resumed run is the uninterrupted one."""

from __future__ import annotations

import json
from pathlib import Path

import onnx
import pytest
import torch

from bilateral_train.cli import main
from bilateral_train.model import Policy, rollout
from bilateral_train.train import ConfigError, Recipe, load_checkpoint

SMALL = ["--layers", "2", "--units", "16", "--window", "30", "--batch", "16", "--batches-per-epoch", "4",
         "--lr", "1e-2", "--threads", "1"]


def train(dataset: Path, out: Path, kind: str, training: str, epochs: int, *extra: str) -> int:
    return main(["train", "--data", str(dataset), "--kind", kind, "--training", training,
                 "--epochs", str(epochs), "--out", str(out), *SMALL, *extra])


@pytest.mark.parametrize("history", ["prime", "trial"])
@pytest.mark.parametrize("training", ["teacher-forcing", "autoregressive"])
def test_training_lowers_the_loss(dataset: Path, tmp_path: Path, training: str, history: str) -> None:
    out = tmp_path / "s2s.onnx"
    assert train(dataset, out, "s2s", training, 25, "--window-history", history, "--prime-steps", "2") == 0
    record = json.loads(out.with_suffix(".train.json").read_text())
    history = record["history"]
    assert history[-1]["train_loss"] < 0.3 * history[0]["train_loss"]
    assert record["best_val_loss"] < 0.5 * history[0]["val_loss"]
    assert record["epochs_used"] == len(history) == 25
    assert out.with_suffix(".loss.png").stat().st_size > 0
    assert record["export_max_abs_diff"] <= 1e-5


def test_s2m_autoregressive_is_refused(dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert train(dataset, tmp_path / "s2m.onnx", "s2m", "autoregressive", 1) == 2
    assert "--kind s2m cannot be trained --training autoregressive" in capsys.readouterr().err
    assert not (tmp_path / "s2m.onnx").exists()
    recipe = Recipe(data=(str(dataset),), kind="s2m", training="autoregressive", layers=1, units=4, window=5,
                    batch=2, epochs=1, lr=1e-3, lr_end=1e-4, patience=1, clip=1.0, seed=0, ar_reset_steps=10,
                    batches_per_epoch=None)
    with pytest.raises(ConfigError, match="no prediction to feed back"):
        recipe.check()


def test_resume_continues_the_same_run(dataset: Path, tmp_path: Path) -> None:
    whole, pieces = tmp_path / "whole.onnx", tmp_path / "pieces.onnx"
    assert train(dataset, whole, "s2s", "autoregressive", 6) == 0
    # Interrupted twice (as if the session were killed), then resumed to the end.
    assert train(dataset, pieces, "s2s", "autoregressive", 6, "--stop-after", "2") == 0
    assert not pieces.exists()
    assert load_checkpoint(pieces.with_suffix(".ckpt.pt"))["epoch"] == 2
    assert train(dataset, pieces, "s2s", "autoregressive", 6, "--resume", "--stop-after", "3") == 0
    assert train(dataset, pieces, "s2s", "autoregressive", 6, "--resume") == 0

    a = json.loads(whole.with_suffix(".train.json").read_text())
    b = json.loads(pieces.with_suffix(".train.json").read_text())
    assert b["epochs_used"] == a["epochs_used"] == 6
    assert [(h["train_loss"], h["val_loss"]) for h in b["history"]] == [(h["train_loss"], h["val_loss"]) for h in a["history"]]
    assert len(b["command_lines"]) == 3
    state_a = load_checkpoint(whole.with_suffix(".ckpt.pt"))["model"]
    state_b = load_checkpoint(pieces.with_suffix(".ckpt.pt"))["model"]
    assert all(torch.equal(state_a[k], state_b[k]) for k in state_a)
    assert whole.read_bytes() != b"" and pieces.stat().st_size == whole.stat().st_size


def test_resume_with_other_options_is_refused(dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "m.onnx"
    assert train(dataset, out, "s2s", "teacher-forcing", 4, "--stop-after", "1") == 0
    assert train(dataset, out, "s2s", "teacher-forcing", 4, "--resume", "--seed", "7") == 2
    assert "seed 0 in the checkpoint, 7 now" in capsys.readouterr().err


def test_export_again_from_the_checkpoint(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "m.onnx"
    assert train(dataset, out, "s2m", "teacher-forcing", 2) == 0
    again = tmp_path / "again.onnx"
    assert main(["export", "--checkpoint", str(out.with_suffix(".ckpt.pt")), "--out", str(again)]) == 0
    assert again.read_bytes() == out.read_bytes()


def test_autoregressive_from_a_teacher_forcing_checkpoint(dataset: Path, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    teacher = tmp_path / "tf.onnx"
    assert train(dataset, teacher, "s2s", "teacher-forcing", 20) == 0
    warm, cold = tmp_path / "warm.onnx", tmp_path / "cold.onnx"
    start = ["--init-from", str(teacher.with_suffix(".ckpt.pt"))]
    assert train(dataset, warm, "s2s", "autoregressive", 2, *start) == 0
    assert train(dataset, cold, "s2s", "autoregressive", 2) == 0
    first = [json.loads(m.with_suffix(".train.json").read_text())["history"][0]["train_loss"] for m in (warm, cold)]
    assert first[0] < 0.5 * first[1]
    meta = {p.key: p.value for p in onnx.load(str(warm)).metadata_props}
    assert meta["bilateral.init_from"].startswith("tf.ckpt.pt: teacher-forcing, best epoch")
    assert meta["bilateral.epochs"] == "2"

    assert train(dataset, tmp_path / "other.onnx", "sm2sm", "autoregressive", 1, *start) == 2
    assert "--kind s2s there, sm2sm here" in capsys.readouterr().err


def test_input_noise_perturbs_the_training_resumes_bit_for_bit_and_is_checked(
        dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    clean, whole, pieces = tmp_path / "clean.onnx", tmp_path / "whole.onnx", tmp_path / "pieces.onnx"
    noise = ("--input-noise", "0.05")
    assert train(dataset, clean, "sm2sm", "teacher-forcing", 4) == 0
    assert train(dataset, whole, "sm2sm", "teacher-forcing", 4, *noise) == 0
    assert train(dataset, pieces, "sm2sm", "teacher-forcing", 4, *noise, "--stop-after", "2") == 0
    assert train(dataset, pieces, "sm2sm", "teacher-forcing", 4, *noise, "--resume") == 0
    history = {p: json.loads(p.with_suffix(".train.json").read_text())["history"] for p in (clean, whole, pieces)}
    losses = {p: [(h["train_loss"], h["val_loss"]) for h in history[p]] for p in history}
    # The noise's draws are part of the checkpoint's random state, so a resumed run is the same run.
    assert losses[pieces] == losses[whole]
    # The same windows (same seed) with noisy inputs: another training loss from the first epoch.
    assert losses[whole][0][0] != losses[clean][0][0]
    assert json.loads(whole.with_suffix(".train.json").read_text())["recipe"]["input_noise"] == 0.05
    assert train(dataset, tmp_path / "bad.onnx", "sm2sm", "teacher-forcing", 1, "--input-noise", "-0.1") == 2
    assert "--input-noise must be 0 or more, got -0.1" in capsys.readouterr().err


@pytest.mark.parametrize("training", ["teacher-forcing", "autoregressive"])
def test_dropout_acts_in_training_only_resumes_bit_for_bit_and_is_checked(
        dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], training: str) -> None:
    clean, whole, pieces = tmp_path / "clean.onnx", tmp_path / "whole.onnx", tmp_path / "pieces.onnx"
    dropout = ("--dropout", "0.3")
    assert train(dataset, clean, "sm2sm", training, 4) == 0
    assert train(dataset, whole, "sm2sm", training, 4, *dropout) == 0
    assert train(dataset, pieces, "sm2sm", training, 4, *dropout, "--stop-after", "2") == 0
    assert train(dataset, pieces, "sm2sm", training, 4, *dropout, "--resume") == 0
    record = {p: json.loads(p.with_suffix(".train.json").read_text()) for p in (clean, whole, pieces)}
    losses = {p: [(h["train_loss"], h["val_loss"]) for h in record[p]["history"]] for p in record}
    # The dropout masks are drawn from the checkpoint's random state: a resumed run is the same run.
    assert losses[pieces] == losses[whole]
    # Same windows, same first weights: the masks alone change the first epoch's training loss.
    assert losses[whole][0][0] != losses[clean][0][0]
    assert record[whole]["recipe"]["dropout"] == 0.3
    # The exported graph is the network without dropout: the export check holds as tightly.
    assert record[whole]["export_max_abs_diff"] <= 1e-5
    assert train(dataset, tmp_path / "one.onnx", "sm2sm", training, 1, "--dropout", "1") == 2
    assert "--dropout must be 0 or more and below 1, got 1.0" in capsys.readouterr().err
    assert train(dataset, tmp_path / "flat.onnx", "sm2sm", training, 1, "--dropout", "0.2", "--layers", "1") == 2
    assert "--dropout acts between LSTM layers; --layers 1 has none" in capsys.readouterr().err


def test_the_rollout_drops_out_as_nn_lstm_does_and_not_in_eval_mode() -> None:
    torch.manual_seed(0)
    policy = Policy(3, 3, 3, 8, dropout=0.5)
    inputs = torch.randn(6, 2, 3)
    policy.eval()
    with torch.no_grad():
        # The recorded input put back at every step is the plain forward pass: in eval mode the
        # step-by-step rollout is the network nn.LSTM runs, dropout or not.
        assert torch.allclose(rollout(policy, inputs, 0, 1), policy(inputs), atol=1e-6)
        policy.train()
        torch.manual_seed(1)
        dropped = rollout(policy, inputs, 0, 1)
        torch.manual_seed(1)
        again = rollout(policy, inputs, 0, 1)
    assert torch.equal(dropped, again)
    assert not torch.allclose(dropped, policy.eval()(inputs), atol=1e-3)


def test_an_ar_run_can_add_the_teacher_forcing_loss_and_only_an_ar_run(
        dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    free, mixed = tmp_path / "free.onnx", tmp_path / "mixed.onnx"
    assert train(dataset, free, "sm2sm", "autoregressive", 2) == 0
    assert train(dataset, mixed, "sm2sm", "autoregressive", 2, "--ar-tf-weight", "1") == 0
    record = {p: json.loads(p.with_suffix(".train.json").read_text()) for p in (free, mixed)}
    # The same windows (same seed) and the same first weights: the first epoch's training loss
    # is the free runs' loss plus the teacher-forced one, so it is larger.
    assert record[mixed]["history"][0]["train_loss"] > record[free]["history"][0]["train_loss"]
    assert record[mixed]["recipe"]["ar_tf_weight"] == 1.0
    assert record[free]["recipe"]["ar_tf_weight"] == 0.0
    assert train(dataset, tmp_path / "tf.onnx", "sm2sm", "teacher-forcing", 1, "--ar-tf-weight", "1") == 2
    assert "--ar-tf-weight is for --training autoregressive" in capsys.readouterr().err
    assert train(dataset, tmp_path / "neg.onnx", "sm2sm", "autoregressive", 1, "--ar-tf-weight", "-1") == 2
    assert "--ar-tf-weight must be 0 or more, got -1.0" in capsys.readouterr().err


def test_master_feedback_feeds_back_the_virtual_master_only(
        dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    import bilateral_train.train as training

    fed_back: list[tuple[int, int]] = []
    real_rollout = training.rollout

    def spy(policy, recorded, fed_back_from, reset_steps, state=None):  # type: ignore[no-untyped-def]
        outputs = real_rollout(policy, recorded, fed_back_from, reset_steps, state=state)
        if torch.is_grad_enabled():  # the training rollouts, not the validation's
            fed_back.append((fed_back_from, reset_steps))
        return outputs

    monkeypatch.setattr(training, "rollout", spy)
    teacher = tmp_path / "tf.onnx"
    assert train(dataset, teacher, "sm2sm", "teacher-forcing", 6) == 0
    start = ("--init-from", str(teacher.with_suffix(".ckpt.pt")))
    models = {feedback: tmp_path / f"{feedback}.onnx" for feedback in ("all", "master")}
    for feedback, out in models.items():
        fed_back.clear()
        assert train(dataset, out, "sm2sm", "autoregressive", 3, *start, "--ar-feedback", feedback,
                     "--ar-reset-steps", "30") == 0
        # Every training rollout: the slave half (the first 9 inputs) recorded, or nothing.
        assert set(fed_back) == {(training.N_SLAVE if feedback == "master" else 0, 30)}
        assert len(fed_back) == 3 * 4
        meta = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
        assert meta["bilateral.ar_feedback"] == feedback
        assert json.loads(out.with_suffix(".train.json").read_text())["recipe"]["ar_feedback"] == feedback
    losses = [json.loads(models[f].with_suffix(".train.json").read_text())["history"][0]["train_loss"]
              for f in ("all", "master")]
    assert losses[0] != losses[1]  # the same windows, other inputs

    assert train(dataset, tmp_path / "s2s.onnx", "s2s", "autoregressive", 1, "--ar-feedback", "master") == 2
    assert "--ar-feedback master is for --kind sm2sm --training autoregressive" in capsys.readouterr().err
    assert train(dataset, tmp_path / "tf2.onnx", "sm2sm", "teacher-forcing", 1, "--ar-feedback", "master") == 2
    assert "got --kind sm2sm --training teacher-forcing" in capsys.readouterr().err


def test_height_shift_moves_each_window_and_its_history_and_resumes_bit_for_bit(
        dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import numpy as np

    from bilateral_train.dataset import Normaliser, load_dataset
    from bilateral_train.kinematics import tip
    from bilateral_train.train import WindowSampler

    trials = load_dataset([dataset]).train
    normaliser = Normaliser.fit(trials)
    plain = WindowSampler(trials, normaliser, 20, prime_steps=2, kind="sm2sm")
    moved = WindowSampler(trials, normaliser, 20, prime_steps=2, kind="sm2sm", height_shift_m=0.006)
    # The same generator state picks the same windows; the shifted sampler then draws the shifts.
    before, history_before, _, _ = plain.draw_weighted_with_history(np.random.default_rng(5), 8)
    after, history_after, lengths, _ = moved.draw_weighted_with_history(np.random.default_rng(5), 8)
    si = lambda x: x.numpy().astype(np.float64) * normaliser.span + normaliser.minimum  # noqa: E731
    for arm in (0, 9):  # both arms of a window by the same amount, every step, history included
        rise = tip(si(after)[..., arm:arm + 3])[..., 2] - tip(si(before)[..., arm:arm + 3])[..., 2]
        assert np.abs(rise - rise[0]).max() < 1e-5  # float32 normalised values
        assert 0.0005 < np.abs(rise[0]).max() <= 0.006 + 1e-5
        if arm == 0:
            shift = rise[0]
        np.testing.assert_allclose(rise[0], shift, atol=1e-5)
        for column in range(8):
            steps = int(lengths[column])
            if steps:
                old = tip(si(history_before)[:steps, column, arm:arm + 3])[:, 2]
                new = tip(si(history_after)[:steps, column, arm:arm + 3])[:, 2]
                np.testing.assert_allclose(new - old, shift[column], atol=1e-5)

    shifted, whole, pieces = tmp_path / "plain.onnx", tmp_path / "whole.onnx", tmp_path / "pieces.onnx"
    option = ("--height-shift-m", "0.005", "--window-history", "trial")
    assert train(dataset, shifted, "sm2sm", "teacher-forcing", 3, "--window-history", "trial") == 0
    assert train(dataset, whole, "sm2sm", "teacher-forcing", 3, *option) == 0
    assert train(dataset, pieces, "sm2sm", "teacher-forcing", 3, *option, "--stop-after", "1") == 0
    assert train(dataset, pieces, "sm2sm", "teacher-forcing", 3, *option, "--resume") == 0
    losses = {p: [(h["train_loss"], h["val_loss"]) for h in json.loads(p.with_suffix(".train.json").read_text())[
        "history"]] for p in (shifted, whole, pieces)}
    assert losses[pieces] == losses[whole]
    assert losses[whole][0][0] != losses[shifted][0][0]
    assert json.loads(whole.with_suffix(".train.json").read_text())["recipe"]["height_shift_m"] == 0.005
    assert train(dataset, tmp_path / "bad.onnx", "sm2sm", "teacher-forcing", 1, "--height-shift-m", "0.05") == 2
    assert "--height-shift-m must be 0 … 0.02, got 0.05" in capsys.readouterr().err


def test_height_shift_can_keep_the_t0_windows_at_their_recorded_height(dataset: Path, tmp_path: Path) -> None:
    import numpy as np

    from bilateral_train.dataset import Normaliser, load_dataset
    from bilateral_train.kinematics import tip
    from bilateral_train.train import WindowSampler

    trials = load_dataset([dataset]).train
    normaliser = Normaliser.fit(trials)
    common = dict(prime_steps=2, kind="sm2sm", t0_windows=3)
    plain = WindowSampler(trials, normaliser, 20, **common)
    shifted = WindowSampler(trials, normaliser, 20, **common, height_shift_m=0.006)
    kept = WindowSampler(trials, normaliser, 20, **common, height_shift_m=0.006, height_shift_t0="keep")
    windows = {name: s.draw(np.random.default_rng(7), 8).numpy().astype(np.float64) * normaliser.span
               + normaliser.minimum for name, s in (("plain", plain), ("shifted", shifted), ("kept", kept))}
    rise = {name: tip(w[..., 0:3])[0, :, 2] - tip(windows["plain"][..., 0:3])[0, :, 2]
            for name, w in windows.items() if name != "plain"}
    # The t0 windows (the first three) stay where they were recorded; every other window is moved
    # by the very shift it gets without the option (same generator draws).
    assert np.abs(rise["kept"][:3]).max() < 1e-6 and np.abs(rise["shifted"][:3]).min() > 1e-5
    np.testing.assert_allclose(rise["kept"][3:], rise["shifted"][3:], atol=1e-6)
    assert train(dataset, tmp_path / "kept.onnx", "sm2sm", "teacher-forcing", 1, "--height-shift-m", "0.005",
                 "--t0-windows", "2", "--height-shift-t0", "keep") == 0
    assert json.loads((tmp_path / "kept.train.json").read_text())["recipe"]["height_shift_t0"] == "keep"


def test_a_finished_run_of_the_same_recipe_is_adopted_not_trained_again(
        dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pilots, procedure = tmp_path / "pilots", tmp_path / "procedure"
    pilots.mkdir()
    procedure.mkdir()
    assert train(dataset, pilots / "tf.onnx", "sm2sm", "teacher-forcing", 3) == 0
    assert train(dataset, pilots / "ar.onnx", "sm2sm", "autoregressive", 2,
                 "--init-from", str(pilots / "tf.ckpt.pt")) == 0
    capsys.readouterr()

    adopt = ["--adopt-from", str(pilots)]
    assert train(dataset, procedure / "tf.onnx", "sm2sm", "teacher-forcing", 3, *adopt) == 0
    assert "adopted" in capsys.readouterr().out
    pilot = json.loads((pilots / "tf.train.json").read_text())
    mine = json.loads((procedure / "tf.train.json").read_text())
    assert mine["history"] == pilot["history"] and mine["wall_time_s"] == pytest.approx(pilot["wall_time_s"], abs=1.0)
    assert mine["command_lines"][:-1] == pilot["command_lines"] and len(mine["command_lines"]) == 2
    assert (procedure / "tf.onnx").read_bytes() == (pilots / "tf.onnx").read_bytes()
    adopted = load_checkpoint(procedure / "tf.ckpt.pt")["adopted_from"]
    assert adopted["checkpoint"] == str((pilots / "tf.ckpt.pt").resolve())

    # The AR run from the adopted start is the pilot's AR run from the pilot's start.
    assert train(dataset, procedure / "ar.onnx", "sm2sm", "autoregressive", 2,
                 "--init-from", str(procedure / "tf.ckpt.pt"), *adopt) == 0
    assert "adopted" in capsys.readouterr().out
    assert (json.loads((procedure / "ar.train.json").read_text())["history"]
            == json.loads((pilots / "ar.train.json").read_text())["history"])

    # Another seed, or a warm start from another run, is another run: trained, not adopted.
    assert train(dataset, procedure / "seed7.onnx", "sm2sm", "teacher-forcing", 3, "--seed", "7", *adopt) == 0
    assert "adopted" not in capsys.readouterr().out
    assert train(dataset, procedure / "ar7.onnx", "sm2sm", "autoregressive", 2,
                 "--init-from", str(procedure / "seed7.ckpt.pt"), *adopt) == 0
    assert "adopted" not in capsys.readouterr().out
    assert len(json.loads((procedure / "ar7.train.json").read_text())["command_lines"]) == 1

    # Two finished runs of the recipe: which one is not clear, so none is taken.
    for suffix in (".onnx", ".train.json", ".ckpt.pt"):
        (pilots / f"tf-copy{suffix}").write_bytes((pilots / f"tf{suffix}").read_bytes())
    assert train(dataset, tmp_path / "again.onnx", "sm2sm", "teacher-forcing", 3, *adopt) == 2
    assert "2 finished runs are this recipe (tf-copy.ckpt.pt, tf.ckpt.pt)" in capsys.readouterr().err
    assert train(dataset, tmp_path / "none.onnx", "sm2sm", "teacher-forcing", 3, "--adopt-from", str(tmp_path / "no")) == 2
    assert "not a folder" in capsys.readouterr().err


def test_the_l1_loss_answers_an_uncertain_moment_with_the_median_not_the_mean(
        dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from bilateral_train.train import weighted_loss
    # A push that comes at one step in four: over many such windows the best constant answer
    # before it is the mean (0.25) under the MSE, and 0 (the median) under the L1.
    targets = torch.tensor([0.0, 0.0, 0.0, 1.0]).reshape(4, 1, 1)

    def best(loss: str) -> float:
        answers = torch.linspace(0, 1, 101)
        costs = [weighted_loss(torch.full_like(targets, float(a)), targets, torch.ones(4, 1), loss) for a in answers]
        return float(answers[int(torch.argmin(torch.stack(costs)))])

    assert best("mse") == pytest.approx(0.25) and best("l1") == pytest.approx(0.0)
    # Through the command line: recorded in the recipe, the validation loss still the MSE, and a
    # resume with the other loss refused.
    out = tmp_path / "l1.onnx"
    assert train(dataset, out, "sm2sm", "teacher-forcing", 2, "--loss", "l1", "--stop-after", "1") == 0
    assert train(dataset, out, "sm2sm", "teacher-forcing", 2, "--resume") == 2
    assert "loss 'l1' in the checkpoint, 'mse' now" in capsys.readouterr().err
    assert train(dataset, out, "sm2sm", "teacher-forcing", 2, "--loss", "l1", "--resume") == 0
    record = json.loads(out.with_suffix(".train.json").read_text())
    assert record["recipe"]["loss"] == "l1"
    with pytest.raises(SystemExit):  # argparse names the choices
        train(dataset, tmp_path / "x.onnx", "s2s", "teacher-forcing", 1, "--loss", "l2")
    assert "invalid choice: 'l2' (choose from 'mse', 'l1')" in capsys.readouterr().err
