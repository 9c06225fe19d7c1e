"""Closed-loop selection (issue 14), priming, t = 0 and letter windows, and the export check's
tolerance: on the tiny synthetic set, with a stub scorer in place of the real system, and one
test through the real `bilateral run` binary."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import onnx
import onnxruntime
import pytest
import torch

from bilateral_train import contract, export, selection, train as training
from bilateral_train.cli import main
from bilateral_train.dataset import (DatasetError, Normaliser, letter_start_records, load_dataset,
                                     stroke_end_records, stroke_start_records)
from bilateral_train.selection import SPLITS, SelectionError, Split, check_split, get_split, parse_condition
from bilateral_train.model import Policy
from bilateral_train.train import Recipe, WindowSampler, load_checkpoint
from synthetic import write_dataset

EPOCHS = 6
BINARY = selection.DEFAULT_BINARY
GOOD_EPOCH = 2  # the stub's closed loop succeeds best here, not where the offline loss is lowest


def recipe(dataset: Path, **changes: Any) -> Recipe:
    options: dict[str, Any] = dict(
        data=(str(dataset),), kind="sm2sm", training="teacher-forcing", layers=2, units=8, window=20, batch=8,
        epochs=EPOCHS, lr=3e-3, lr_end=3e-4, patience=40, clip=1.0, seed=5, ar_reset_steps=10,
        batches_per_epoch=3, select_every=1, select_split="drawing-pilot",
    )
    return Recipe(**(options | changes))


class StubScorer:
    """Scores by the snapshot's epoch (from its file name) and remembers what the model
    answers to a fixed input, to check later which weights were shipped."""

    def __init__(self, successes: dict[int, int]) -> None:
        self.successes = successes
        self.answers: dict[int, np.ndarray] = {}
        self.calls: list[int] = []

    def __call__(self, model: Path, split: Split) -> dict[str, Any]:
        epoch = int(model.stem.split("-")[1])
        self.calls.append(epoch)
        self.answers[epoch] = answer(model)
        k = self.successes.get(epoch, 0)
        return {"successes": k, "trials": split.size, "secondary": k / split.size,
                "per_condition": {split.conditions[0]: f"{k}/{split.trials}"}, "seconds": 0.0}


def answer(model: Path) -> np.ndarray:
    session = onnxruntime.InferenceSession(str(model), providers=["CPUExecutionProvider"])
    layers, units = (int(m.value) for m in onnx.load(str(model)).metadata_props
                     if m.key in ("bilateral.layers", "bilateral.units"))
    zeros = np.zeros((layers, 1, units), np.float32)
    out, _, _ = session.run(None, {"state_in": np.full((1, 18), 0.5, np.float32), "h_in": zeros, "c_in": zeros})
    return out


def metadata(model: Path) -> dict[str, str]:
    return {p.key: p.value for p in onnx.load(str(model)).metadata_props}


def test_selection_ships_the_closed_loop_winner_not_the_lowest_loss(dataset: Path, tmp_path: Path) -> None:
    scorer = StubScorer({GOOD_EPOCH: 30, 5: 12})
    out = tmp_path / "m.onnx"
    record = training.train(recipe(dataset), out, tmp_path / "m.pt", False, "test", scorer=scorer)
    assert record is not None
    assert scorer.calls == list(range(1, EPOCHS + 1))
    # The offline loss is lowest elsewhere; the closed loop picks GOOD_EPOCH.
    assert record["best_epoch"] != GOOD_EPOCH
    assert record["shipped_epoch"] == GOOD_EPOCH
    np.testing.assert_array_equal(answer(out), scorer.answers[GOOD_EPOCH])
    assert not np.array_equal(answer(out), scorer.answers[record["best_epoch"]])
    chosen = record["selection"]
    assert chosen["pick"]["epoch"] == GOOD_EPOCH and chosen["pick"]["successes"] == 30
    assert [s["epoch"] for s in chosen["snapshots"]] == list(range(1, EPOCHS + 1))
    assert chosen["split"]["name"] == "drawing-pilot" and min(chosen["split"]["seeds"]) >= 10000
    on_disk = json.loads(out.with_suffix(".train.json").read_text())
    assert on_disk["selection"]["pick"]["epoch"] == GOOD_EPOCH
    meta = metadata(out)
    assert meta["bilateral.best_epoch"] == str(GOOD_EPOCH)
    assert meta["bilateral.selection"] == "closed-loop"
    assert meta["bilateral.selection_score"].startswith(f"30/{SPLITS['drawing-pilot'].size}")
    assert meta["bilateral.selection_scores"].split(",")[GOOD_EPOCH - 1] == f"{GOOD_EPOCH}:30/36"
    assert "inclination=-25,line=A" in meta["bilateral.selection_split"]
    assert float(meta["bilateral.val_loss"]) == pytest.approx(on_disk["history"][GOOD_EPOCH - 1]["val_loss"], rel=1e-5)
    contract.check_file(out)
    assert out.with_suffix(".loss.png").stat().st_size > 0


def test_ties_go_to_the_lower_validation_loss(dataset: Path, tmp_path: Path) -> None:
    scorer = StubScorer({e: 7 for e in range(1, EPOCHS + 1)})
    record = training.train(recipe(dataset), tmp_path / "m.onnx", tmp_path / "m.pt", False, "test", scorer=scorer)
    assert record is not None
    losses = {h["epoch"]: h["val_loss"] for h in record["history"]}
    assert record["shipped_epoch"] == min(losses, key=losses.get) == record["best_epoch"]
    assert selection.better({"successes": 3, "val_loss": 9.0}, {"successes": 2, "val_loss": 0.1})
    assert not selection.better({"successes": 3, "val_loss": 0.2}, {"successes": 3, "val_loss": 0.1})


def test_the_writing_measure_counts_correct_letters_that_no_run_shows() -> None:
    # One wrong stroke early puts every later letter out of order for the verdict (no run),
    # yet three letters were correct: that trial must score above one with more ink inside
    # the outline and no correct letter.
    base = {"letters_required": 5, "letters_correct_in_a_row": 0, "letters_attempted": 5}
    letters = selection.secondary_measure("writing", base | {"letters_correct_anywhere": 3, "ink_inside_outline": 0.8})
    ink = selection.secondary_measure("writing", base | {"letters_correct_anywhere": 0, "ink_inside_outline": 0.9})
    assert letters > ink
    assert selection.secondary_measure("writing", base | {"ink_inside_outline": 0.9}) == ink  # older summaries
    full = {"letters_required": 5, "letters_correct_in_a_row": 5, "letters_correct_anywhere": 5,
            "letters_attempted": 5, "strokes_in_order": 9, "stroke_pairs": 9, "ink_inside_outline": 1.0}
    assert selection.secondary_measure("writing", full) == 1.0


def test_the_writing_measure_scores_the_stroke_order_not_one_clean_stroke() -> None:
    # Three behaviours the letter-B pilots showed (onnx/retrain, ninth sitting): one clean
    # stroke and then nothing; stems again and again, all inside the outline; B after B with
    # the strokes in the template's order but no letter judged correct.
    none_correct = {"letters_required": 5, "letters_correct_in_a_row": 0, "letters_correct_anywhere": 0}
    one_stroke = selection.secondary_measure("writing", none_correct | {
        "letters_attempted": 1, "strokes_in_order": 0, "stroke_pairs": 0, "ink_inside_outline": 1.0})
    stems = selection.secondary_measure("writing", none_correct | {
        "letters_attempted": 6, "strokes_in_order": 0, "stroke_pairs": 11, "ink_inside_outline": 1.0})
    in_order = selection.secondary_measure("writing", none_correct | {
        "letters_attempted": 5, "strokes_in_order": 9, "stroke_pairs": 9, "ink_inside_outline": 0.8})
    assert one_stroke <= 0.05
    assert one_stroke < stems < in_order
    # A coin toss over the order scores between the two.
    coin = selection.secondary_measure("writing", none_correct | {
        "letters_attempted": 5, "strokes_in_order": 5, "stroke_pairs": 10, "ink_inside_outline": 0.9})
    assert stems < coin < in_order


def test_ties_in_successes_go_to_the_higher_secondary_measure() -> None:
    # No snapshot succeeds anywhere (early erasing and writing): how close they came decides,
    # before the offline loss.
    closer = {"successes": 0, "secondary": 0.6, "val_loss": 0.3}
    farther = {"successes": 0, "secondary": 0.2, "val_loss": 0.1}
    assert selection.better(closer, farther)
    assert not selection.better(farther, closer)
    # More successes still win whatever the secondary measure says.
    assert selection.better({"successes": 1, "secondary": 0.0, "val_loss": 9.0}, closer)
    # Equal secondary measures fall back to the offline loss.
    assert selection.better(farther | {"secondary": 0.6}, closer)


def test_selection_resumes_with_its_scores(dataset: Path, tmp_path: Path) -> None:
    scores = {GOOD_EPOCH: 5, 4: 9}
    whole = training.train(recipe(dataset), tmp_path / "a.onnx", tmp_path / "a.pt", False, "test",
                           scorer=StubScorer(scores))
    stopped = training.train(recipe(dataset), tmp_path / "b.onnx", tmp_path / "b.pt", True, "test",
                             stop_after=3, scorer=StubScorer(scores))
    assert stopped is None
    kept = load_checkpoint(tmp_path / "b.pt")["selection"]
    assert [s["epoch"] for s in kept["snapshots"]] == [1, 2, 3] and kept["pick"]["epoch"] == GOOD_EPOCH
    later = StubScorer(scores)
    resumed = training.train(recipe(dataset), tmp_path / "b.onnx", tmp_path / "b.pt", True, "test", scorer=later)
    assert resumed is not None and whole is not None
    assert later.calls == [4, 5, 6]  # the scored snapshots came from the checkpoint
    assert resumed["selection"]["snapshots"] == whole["selection"]["snapshots"]
    assert resumed["shipped_epoch"] == whole["shipped_epoch"] == 4
    np.testing.assert_array_equal(answer(tmp_path / "a.onnx"), answer(tmp_path / "b.onnx"))


def test_a_failed_snapshot_export_is_skipped_the_final_one_refused(dataset: Path, tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    real = training.export_snapshot

    def flaky(checkpoint: dict[str, Any], snapshot: dict[str, Any], out: Path) -> float:
        if snapshot["epoch"] == GOOD_EPOCH:
            raise export.ExportError(f"{out}: onnxruntime differs from PyTorch by 2e-4 (> 0.0001)")
        return real(checkpoint, snapshot, out)

    monkeypatch.setattr(training, "export_snapshot", flaky)
    record = training.train(recipe(dataset), tmp_path / "m.onnx", tmp_path / "m.pt", False, "test",
                            scorer=StubScorer({GOOD_EPOCH: 30, 3: 4}))
    assert record is not None and record["epochs_used"] == EPOCHS
    skipped = [s for s in record["selection"]["snapshots"] if s.get("skipped")]
    assert [s["epoch"] for s in skipped] == [GOOD_EPOCH] and "differs from PyTorch" in skipped[0]["skipped"]
    assert record["shipped_epoch"] == 3
    assert "snapshot skipped" in capsys.readouterr().out
    assert metadata(tmp_path / "m.onnx")["bilateral.selection_scores"].split(",")[1] == f"{GOOD_EPOCH}:skipped"

    # The final export still refuses a model that fails the check.
    monkeypatch.setattr(export, "max_abs_difference", lambda *_: 1.0)
    code = main(["export", "--checkpoint", str(tmp_path / "m.pt"), "--out", str(tmp_path / "bad.onnx")])
    assert code == 2 and not (tmp_path / "bad.onnx").exists()
    assert "differs from PyTorch by 1" in capsys.readouterr().err


def test_a_snapshot_the_system_cannot_score_is_skipped_and_training_goes_on(
        dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    stub = StubScorer({GOOD_EPOCH: 30, 3: 4})

    def overloaded(model: Path, split: Split) -> dict[str, Any]:
        if int(model.stem.split("-")[1]) == GOOD_EPOCH:
            raise selection.ScoringUnavailable("not scored in 3 attempts: 1 of 48 trials lost, the first: "
                                               "the run did not finish within 54.0 s")
        return stub(model, split)

    record = training.train(recipe(dataset), tmp_path / "m.onnx", tmp_path / "m.pt", False, "test",
                            scorer=overloaded)
    assert record is not None and record["epochs_used"] == EPOCHS
    skipped = [s for s in record["selection"]["snapshots"] if s.get("skipped")]
    assert [s["epoch"] for s in skipped] == [GOOD_EPOCH] and "did not finish within" in skipped[0]["skipped"]
    # The pick is among the scored snapshots only.
    assert record["shipped_epoch"] == 3
    assert "left unscored, training goes on" in capsys.readouterr().out


def fake_system(tmp_path: Path, lost_runs: int) -> Path:
    """A `bilateral` that loses its trial (index.json, exit status 1, as after a trial the
    supervisor gave up on) on its first `lost_runs` calls, then runs it; with the process
    binaries beside it, as the scorer's private copy needs."""
    release = tmp_path / "release"
    release.mkdir()
    calls = tmp_path / "calls"
    script = f"""#!/bin/sh
out=""
while [ $# -gt 0 ]; do [ "$1" = "--out" ] && out="$2"; shift; done
mkdir -p "$out"
echo x >> {calls}
if [ "$(wc -l < {calls})" -le {lost_runs} ]; then
  echo '{{"trials": [{{"trial": "trial-000", "success": false, "lost": "trial 0 (inclination=-25,line=B, seed 10001): the run did not finish within 18.0 s"}}]}}' > "$out/index.json"
  exit 1
fi
mkdir -p "$out/trial-000"
echo '{{"success": true, "condition": "inclination=-25,line=B", "seed": 10001, "line_along_edge_m": 0.06}}' > "$out/trial-000/summary.json"
"""
    (release / "bilateral").write_text(script)
    (release / "bilateral").chmod(0o755)
    for name in selection.PROCESS_BINARIES:
        (release / name).write_text("#!/bin/sh\n")
        (release / name).chmod(0o755)
    return release / "bilateral"


def test_lost_trials_are_scored_again_then_the_snapshot_is_left_unscored(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(selection, "ort_dylib_path", lambda: "/nonexistent/libonnxruntime.so")
    split = get_split("drawing-one", "drawing")
    model = tmp_path / "epoch-0001.onnx"
    model.write_bytes(b"")
    # Lost once: the second attempt's score, with the attempts it took.
    once = tmp_path / "once"
    once.mkdir()
    score = selection.BilateralScorer(fake_system(once, lost_runs=1), jobs=1, retry_pause_s=0.0)(model, split)
    assert (score["successes"], score["trials"], score["attempts"]) == (1, 1, 2) and "lost" not in score
    assert "attempt 1 of 3 failed" in capsys.readouterr().err
    # Lost every time: not the model's score, so no score at all.
    always = tmp_path / "always"
    always.mkdir()
    scorer = selection.BilateralScorer(fake_system(always, lost_runs=99), jobs=1, retry_pause_s=0.0)
    with pytest.raises(selection.ScoringUnavailable, match="not scored in 3 attempts.*did not finish within"):
        scorer(model, split)
    assert (always / "calls").read_text().count("x") == 3


def test_the_export_tolerance_is_one_float32_can_meet() -> None:
    # 1.02e-5 (a correct snapshot that used to kill a run) passes; an export bug's 1e-2 does not.
    assert 1.02e-5 <= export.TOLERANCE < 1e-2


def test_splits_are_disjoint_from_the_reported_protocol() -> None:
    for split in SPLITS.values():
        check_split(split)
    drawing = SPLITS["drawing-offgrid"]
    for bad, why in (
        (Split("x", "drawing", ("inclination=-25,line=A", "inclination=20,line=C"), 10001, 1, 3.0), "inclination=20"),
        (Split("x", "erasing", ("height=40", "height=45"), 10001, 1, 8.0), "height=45"),
        (Split("x", "writing", ("height=65,letter=B",), 10001, 1, 20.0), "letter=B"),
        (Split("x", "drawing", drawing.conditions, 1, 2, 3.0), "seed 1 < 10000"),
    ):
        with pytest.raises(SelectionError, match=why):
            check_split(bad)
    if BINARY.is_file():  # the real scorer checks whatever split it is handed
        with pytest.raises(SelectionError, match="reported protocol"):
            selection.BilateralScorer(BINARY)(Path("unused.onnx"), Split("x", "erasing", ("height=35",), 10001, 1, 8.0))
    assert get_split("writing-between", "writing", ["letter=A"]).conditions == (
        "height=45,letter=A", "height=60,letter=A", "height=70,letter=A")
    heights = get_split("writing-heights", "writing", ["letter=B"])
    assert [parse_condition("writing", c)[1] for c in heights.conditions] == [35, 40, 45, 50, 60, 70, 75]
    assert heights.size == 14 and heights.name == "writing-heights[letter=B]"
    near = get_split("writing-near", "writing", ["letter=A"])
    assert [parse_condition("writing", c)[1] for c in near.conditions] == [45, 50, 60, 70]
    assert near.size == 16 and len(set(near.seeds)) == 4
    with pytest.raises(SelectionError, match="is a drawing split"):
        get_split("drawing-offgrid", "erasing")


def test_selection_options_are_checked(dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = ["train", "--data", str(dataset), "--kind", "s2s", "--training", "teacher-forcing", "--epochs", "1",
            "--out", str(tmp_path / "m.onnx")]
    assert main(base + ["--select-every", "2"]) == 2
    assert "--select-every and --select-split go together" in capsys.readouterr().err
    assert main(base + ["--select-every", "2", "--select-split", "erasing-between"]) == 2
    assert "is a erasing split, the data is drawing" in capsys.readouterr().err
    assert main(base + ["--select-every", "1", "--select-split", "drawing-one",
                        "--select-binary", str(tmp_path / "none")]) == 2
    assert "needs this binary" in capsys.readouterr().err


def test_priming_is_declared_and_matches_the_runtime(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "p.onnx"
    r = recipe(dataset, prime_steps=4, t0_windows=3, select_every=None, select_split=None, epochs=2)
    record = training.train(r, out, tmp_path / "p.pt", False, "test")
    assert record is not None and record["prime_steps"] == 4
    meta = metadata(out)
    assert meta["bilateral.prime_steps"] == "4"
    # The runtime's first command: the first input 4 times, outputs unused, then once more.
    checkpoint = load_checkpoint(tmp_path / "p.pt")
    normaliser = Normaliser(np.array(checkpoint["normaliser"]["min"]), np.array(checkpoint["normaliser"]["max"]))
    validation = training.validation_sequences(load_dataset([dataset]).validation, normaliser, "sm2sm")
    first = validation[0, :1].numpy()
    session = onnxruntime.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    h = c = np.zeros((2, 1, 8), np.float32)
    for _ in range(5):
        command, h, c = session.run(None, {"state_in": first, "h_in": h, "c_in": c})
    with torch.no_grad():
        offline = training.runtime_rollout(export.policy_from_checkpoint(checkpoint), "sm2sm", validation[:-1, :1], 4)
    np.testing.assert_allclose(command[0], offline[0, 0].numpy(), atol=1e-5)
    with pytest.raises(contract.ContractError, match="prime_steps = 99"):
        contract.check_metadata(meta | {"bilateral.prime_steps": "99"}, "m.onnx")


def test_primed_and_t0_windows(dataset: Path) -> None:
    trials = load_dataset([dataset]).train
    normaliser = Normaliser.fit(trials)
    sampler = WindowSampler(trials, normaliser, 20, prime_steps=3, kind="sm2sm", t0_windows=4)
    window = sampler.draw(np.random.default_rng(0), 10).numpy()
    assert window.shape == (3 + 20 + 1, 10, 18)
    for b in range(4):  # t = 0 windows: 3 copies of the first runtime input, then the recording
        slave = window[3, b, :9] * normaliser.span[:9] + normaliser.minimum[:9]
        runtime_first = normaliser.normalise(training.first_input(np.concatenate([slave, np.zeros(9)])[None], "sm2sm"))
        for k in range(3):
            np.testing.assert_allclose(window[k, b], runtime_first[0], atol=1e-5)
    # Without the options the draws are the old ones (old checkpoints resume bit for bit).
    plain = WindowSampler(trials, normaliser, 20)
    assert plain.draw(np.random.default_rng(0), 10).shape == (21, 10, 18)


def test_window_history_is_the_trial_before_the_window(dataset: Path) -> None:
    trials = load_dataset([dataset]).train
    normaliser = Normaliser.fit(trials)
    sampler = WindowSampler(trials, normaliser, 20, prime_steps=3, kind="sm2sm", t0_windows=4)
    plain = sampler.draw(np.random.default_rng(0), 10)
    window, history, lengths = sampler.draw_with_history(np.random.default_rng(0), 10)
    assert torch.equal(window, plain)  # the same windows: only what comes before them is added
    assert lengths.tolist()[:4] == [3] * 4 and int(lengths.max()) > 3
    assert history.shape == (int(lengths.max()), 10, 18)
    for b, length in enumerate(lengths.tolist()):
        # The history ends where the window's P steps of context end, and is zero beyond.
        tail = history[length - 3 : length, b] if length > 3 else history[:length, b]
        assert torch.equal(tail, window[3 - len(tail) : 3, b])
        assert not history[length:, b].any()

    policy = Policy(18, 18, 2, 8)
    lengths[1] = 0  # a row with no history starts from zeros
    h, c = training.history_state(policy, history, lengths)
    for b, length in enumerate(lengths.tolist()):
        if length == 0:
            assert not h[:, b].any() and not c[:, b].any()
            continue
        _, (h_b, c_b) = policy.lstm(history[:length, b : b + 1])
        torch.testing.assert_close(h[:, b], h_b[:, 0])
        torch.testing.assert_close(c[:, b], c_b[:, 0])


def test_letter_starts_from_the_plan_segments(tmp_path: Path) -> None:
    per_letter = 6  # segments per letter: 4 letters -> 4 * 6 - 2 = 22 segments
    segments = np.repeat(np.arange(22), 50)
    array = np.zeros(len(segments), dtype=[("plan_segment", "<u4")])
    array["plan_segment"] = segments
    np.save(tmp_path / "samples.npy", array)
    assert letter_start_records(tmp_path / "samples.npy") == [0] + [50 * per_letter * n for n in (1, 2, 3)]
    array["plan_segment"] = np.minimum(segments, 20)
    np.save(tmp_path / "samples.npy", array)
    with pytest.raises(DatasetError, match="not 4 letters of a writing plan"):
        letter_start_records(tmp_path / "samples.npy")


def save_marking(path: Path, marking: np.ndarray) -> Path:
    """A samples.npy with only a `marking` field."""
    array = np.zeros(len(marking), dtype=[("marking", "<u4")])
    array["marking"] = marking
    np.save(path, array)
    return path


def pen_down(begin: int, end: int):
    """A write_dataset edit that puts the pen on the paper for records begin … end - 1."""
    def edit(trial: int, records: np.ndarray) -> np.ndarray:
        marked = np.zeros(len(records), dtype=records.dtype.descr + [("marking", "<u4")])
        for name in records.dtype.names:
            marked[name] = records[name]
        marked["marking"][begin:end] = 1
        return marked
    return edit


def test_stroke_starts_after_a_lift_not_the_pen_brushing_the_paper(tmp_path: Path) -> None:
    marking = np.zeros(4000, np.uint32)
    marking[200:900] = 1  # the first stroke
    marking[1400:1410] = 1  # the pen brushes the paper as it lands: not a stroke
    marking[1550:2200] = 1  # the second stroke, 650 ms after the first ended
    marking[2300:2800] = 1  # on again after 100 ms: the same stroke went on, not a new start
    marking[3200:3240] = 1  # 40 ms: too short to be a stroke
    save_marking(tmp_path / "samples.npy", marking)
    assert stroke_start_records(tmp_path / "samples.npy") == [200, 1550]
    np.save(tmp_path / "samples.npy", np.zeros(10, dtype=[("plan_segment", "<u4")]))
    with pytest.raises(DatasetError, match="no field 'marking'"):
        stroke_start_records(tmp_path / "samples.npy")


def test_stroke_ends_in_a_lift_not_where_the_pen_brushes_the_paper_again(tmp_path: Path) -> None:
    marking = np.zeros(4000, np.uint32)
    marking[200:900] = 1  # the first stroke, lifted at 900
    marking[950:958] = 1  # the pen brushes the paper again as it moves on: not a stroke
    marking[1550:2200] = 1  # the second stroke, 650 ms later: it ends at 2200 …
    marking[2300:2800] = 1  # … no: on again after 100 ms, the same stroke goes on to 2800
    marking[3500:4000] = 1  # down when the recording stops: no lift recorded
    save_marking(tmp_path / "samples.npy", marking)
    assert stroke_end_records(tmp_path / "samples.npy") == [900, 2800]
    np.save(tmp_path / "samples.npy", np.zeros(10, dtype=[("plan_segment", "<u4")]))
    with pytest.raises(DatasetError, match="no field 'marking'.*stroke ends"):
        stroke_end_records(tmp_path / "samples.npy")


def test_stroke_end_weights_fall_around_the_lift_and_the_larger_weight_holds(tmp_path: Path) -> None:
    pen = pen_down(100, 500)  # lands at record 100 (step 5), lifts at 500 (step 25)
    folder = write_dataset(tmp_path / "demo", seconds=1.2, edit=pen)
    trials = load_dataset([folder]).train
    normaliser = Normaliser.fit(trials)
    which, starts = np.array([0]), np.array([0])
    steps = np.arange(40) + 1  # target j is the input of step j + 1
    (s_before, s_after), (e_before, e_after) = training.STROKE_START_STEPS, training.STROKE_END_STEPS
    near_start = (steps >= 5 - s_before) & (steps < 5 + s_after)
    near_end = (steps >= 25 - e_before) & (steps < 25 + e_after)
    assert (near_start & near_end).any(), "the test needs the two spans to overlap"
    ends = WindowSampler(trials, normaliser, 40, kind="sm2sm", stroke_end_weight=3.0)
    np.testing.assert_array_equal(ends.target_weights(which, starts).numpy()[:, 0], np.where(near_end, 3.0, 1.0))
    both = WindowSampler(trials, normaliser, 40, kind="sm2sm", stroke_start_weight=5.0, stroke_end_weight=3.0)
    expected = np.where(near_start, 5.0, np.where(near_end, 3.0, 1.0))
    np.testing.assert_array_equal(both.target_weights(which, starts).numpy()[:, 0], expected)
    lighter = WindowSampler(trials, normaliser, 40, kind="sm2sm", stroke_start_weight=0.5, stroke_end_weight=3.0)
    expected = np.where(near_end, 3.0, np.where(near_start, 0.5, 1.0))
    np.testing.assert_array_equal(lighter.target_weights(which, starts).numpy()[:, 0], expected)


def test_stroke_start_weights_fall_on_the_targets_around_the_pen_landing(tmp_path: Path) -> None:
    pen = pen_down(600, 1000)  # one stroke, landing at record 600 (step 30)
    folder = write_dataset(tmp_path / "demo", seconds=1.2, edit=pen)
    trials = load_dataset([folder]).train
    normaliser = Normaliser.fit(trials)
    sampler = WindowSampler(trials, normaliser, 40, prime_steps=3, kind="sm2sm", stroke_start_weight=5.0)
    which = np.array([0, 0, 1])  # phase offsets 0 and 1 of the first trial and offset 0 of another
    which[2] = contract.RECORDS_PER_STEP
    starts = np.array([0, 10, 20])
    weights = sampler.target_weights(which, starts).numpy()
    assert weights.shape == (40, 3)
    before, after = training.STROKE_START_STEPS
    for b, start in enumerate(starts):
        # Target j of a window is the input of step start + j + 1 (the landing is step 30).
        steps = start + np.arange(40) + 1
        heavy = (steps >= 30 - before) & (steps < 30 + after)
        np.testing.assert_array_equal(weights[:, b], np.where(heavy, 5.0, 1.0))
    assert WindowSampler(trials, normaliser, 40).target_weights(which, starts) is None
    # The weighted loss is the plain one when every weight is 1, and leans on the heavy steps.
    predicted, targets = torch.zeros(40, 3, 18), torch.ones(40, 3, 18)
    targets[0] = 3.0  # an error only where the weights are 1 (step 1 of window 0)
    plain = torch.nn.functional.mse_loss(predicted, targets)
    torch.testing.assert_close(training.weighted_loss(predicted, targets, torch.ones(40, 3)), plain)
    assert training.weighted_loss(predicted, targets, torch.from_numpy(weights)) < plain


def test_first_steps_weights_fall_on_the_first_commands_of_every_trial(tmp_path: Path) -> None:
    folder = write_dataset(tmp_path / "demo", seconds=1.2)
    trials = load_dataset([folder]).train
    normaliser = Normaliser.fit(trials)
    sampler = WindowSampler(trials, normaliser, 30, prime_steps=3, kind="sm2sm", first_steps_weight=10.0)
    which = np.array([0, contract.RECORDS_PER_STEP - 1, contract.RECORDS_PER_STEP, 0])
    starts = np.array([0, 0, 0, 5])  # three windows at t = 0 (other phase offsets, another trial), one later
    weights = sampler.target_weights(which, starts).numpy()
    for b, start in enumerate(starts):
        steps = start + np.arange(30) + 1  # target j is the input of step start + j + 1
        np.testing.assert_array_equal(weights[:, b], np.where(steps <= training.FIRST_STEPS, 10.0, 1.0))
    # --first-steps N: a longer span, through the writer's still lead-in to the first stroke's start.
    longer = WindowSampler(trials, normaliser, 30, prime_steps=3, kind="sm2sm", first_steps_weight=10.0,
                           first_steps=25).target_weights(which, starts).numpy()
    for b, start in enumerate(starts):
        steps = start + np.arange(30) + 1
        np.testing.assert_array_equal(longer[:, b], np.where(steps <= 25, 10.0, 1.0))
    recipe = dict(data=("d",), kind="sm2sm", training="teacher-forcing", layers=1, units=4, window=5, batch=2,
                  epochs=1, lr=1e-3, lr_end=1e-4, patience=1, clip=1.0, seed=0, ar_reset_steps=10,
                  batches_per_epoch=None)
    with pytest.raises(training.ConfigError, match="--first-steps-weight must be positive, got 0"):
        training.Recipe(**recipe, first_steps_weight=0.0).check()
    with pytest.raises(training.ConfigError, match="--first-steps must be at least 1, got 0"):
        training.Recipe(**recipe, first_steps_weight=10.0, first_steps=0).check()


def test_a_model_the_inference_refuses_scores_zero_other_failures_stop() -> None:
    refused = ("error: starting trial 0: inference exited before it was ready (exit status: 1); its log ends: | "
               "ERROR inference: warming up /tmp/s/epoch-0001.onnx: predicted tau_s3 = -0.0580 is outside the "
               "trained range [-0.0333, 0.0160] by more than 0.5 of the range")
    assert selection.refused_by_inference(refused)
    assert not selection.refused_by_inference("error: cannot start bilateral-sim: No such file or directory")
    trials = [{"success": False, "secondary": 0.0, "refused": "warming up …"}, {"success": True, "secondary": 1.0}]
    score = selection.score_trials(trials, {"c": trials})
    assert (score["successes"], score["trials"], score["refused"]) == (1, 2, "warming up …")


def test_a_lost_trial_is_a_failure_with_its_reason(tmp_path: Path) -> None:
    # `bilateral run` went on after trial 1 lost its inference process (exit status 1): the
    # lost trial has no folder, index.json says why.
    (tmp_path / "trial-000").mkdir()
    (tmp_path / "trial-000" / "summary.json").write_text(json.dumps(
        {"success": True, "condition": "inclination=-25,line=B", "seed": 10001, "line_along_edge_m": 0.07}))
    reason = "trial 1 (inclination=-25,line=B, seed 10002): inference failed (signal: 9 (SIGKILL))"
    (tmp_path / "index.json").write_text(json.dumps({"trials": [
        {"trial": "trial-000", "success": True}, {"trial": "trial-001", "success": False, "lost": reason}]}))
    trials = selection.read_trials("drawing", tmp_path, 2)
    assert [t["success"] for t in trials] == [True, False]
    assert trials[1]["lost"] == reason and trials[1]["secondary"] == 0.0
    score = selection.score_trials(trials, {"c": trials})
    assert (score["successes"], score["lost"]) == (1, [reason])
    # A trial neither finished nor lost is an error of the system, not a score.
    (tmp_path / "index.json").write_text(json.dumps({"trials": [{"trial": "trial-000", "success": True}]}))
    with pytest.raises(SelectionError, match="trial-001"):
        selection.read_trials("drawing", tmp_path, 2)


def test_a_trial_lost_to_the_models_own_refused_prediction_is_a_failure_not_scored_again(tmp_path: Path) -> None:
    # Mid-trial the inference refuses a prediction out of the trained range and stops (as it
    # must); lockstep makes that the same on every attempt, so it is the model failing the
    # trial, not a lost trial to score again (a retry would lose it again and leave the
    # snapshot unscored). The reason is what `bilateral run` writes into index.json.
    (tmp_path / "trial-000").mkdir()
    (tmp_path / "trial-000" / "summary.json").write_text(json.dumps(
        {"success": True, "condition": "height=40", "seed": 10001, "reversals": 6, "reversals_required": 5,
         "reversals_in_band": 6}))
    refusal = ("2026-12-23T12:39:08.691462Z ERROR inference: /tmp/bilateral-snapshot-gj3n0efr/epoch-0080.onnx: "
               "step at cycle 7780 refused: predicted theta_s3 = 0.1712 is outside the trained range "
               "[0.2337, 0.3534] by more than 0.5 of the range; the controller holds safe stop")
    reason = ("trial 1 (height=40, seed 10002): inference failed (exit status: 1); its log "
              "(/tmp/s/g00/.trial-001.partial/logs/inference.log) ends:\n"
              "2026-12-23T12:39:08.146873Z  INFO inference: Finished after 401 steps, 0 deadline misses\n" + refusal)
    (tmp_path / "index.json").write_text(json.dumps({"trials": [
        {"trial": "trial-000", "success": True}, {"trial": "trial-001", "success": False, "lost": reason}]}))
    trials = selection.read_trials("erasing", tmp_path, 2)
    assert [t["success"] for t in trials] == [True, False]
    assert trials[1]["refused"] == refusal and "lost" not in trials[1]
    score = selection.score_trials(trials, {"c": trials})
    assert (score["successes"], score["trials"]) == (1, 2) and "lost" not in score
    # The same process lost to a signal, or a log that says nothing of the model, stays lost.
    for other in ["trial 1 (height=40, seed 10002): inference failed (signal: 9 (SIGKILL))",
                  "trial 1 (height=40, seed 10002): hardware failed (exit status: 1); its log ends:\n" + refusal]:
        (tmp_path / "index.json").write_text(json.dumps({"trials": [
            {"trial": "trial-000", "success": True}, {"trial": "trial-001", "success": False, "lost": other}]}))
        assert selection.read_trials("erasing", tmp_path, 2)[1]["lost"] == other



@pytest.mark.skipif(not BINARY.is_file(), reason=f"{BINARY} not built (cargo build --release --bins)")
def test_the_real_system_scores_a_tiny_model(dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "tiny.onnx"
    assert main(["train", "--data", str(dataset), "--kind", "s2m", "--training", "teacher-forcing", "--epochs", "1",
                 "--layers", "1", "--units", "4", "--window", "20", "--batch", "4", "--out", str(out)]) == 0
    split = get_split("drawing-one", "drawing")
    score = selection.BilateralScorer(BINARY, jobs=1, keep=tmp_path / "kept")(out, split)
    summary = json.loads((tmp_path / "kept" / "tiny" / "g00" / "trial-000" / "summary.json").read_text())
    assert summary["condition"].startswith("inclination=-25") and summary["seed"] == 10001
    assert (score["successes"], score["trials"]) == (int(summary["success"]), 1)
    assert math.isclose(score["secondary"], min(summary["line_along_edge_m"] / 0.05, 1.0))
    assert score["per_condition"] == {"inclination=-25,line=B": f"{int(summary['success'])}/1"}
    # `score` runs the same scorer on a finished model and says so in one line.
    assert main(["score", str(out), "--split", "drawing-one", "--jobs", "1"]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert line.startswith(f"tiny.onnx: {int(summary['success'])}/1 on drawing-one (secondary ")
    assert line.endswith(f"| inclination=-25,line=B:{int(summary['success'])}/1")
    assert main(["score", str(out), "--split", "drawing-one", "--jobs", "1", "--trials", "2", "--seed", "20001"]) == 0
    assert "/2 on drawing-one (secondary " in capsys.readouterr().out
    assert main(["score", str(out), "--split", "drawing-one", "--seed", "5"]) == 2
    assert "seed 5 < 10000 overlaps the protocol's" in capsys.readouterr().err
    assert main(["score", str(out), "--split", "erasing-between"]) == 2
    assert "is a erasing split, the data is drawing" in capsys.readouterr().err


def test_first_command_error_is_measured_as_the_runtime_primes(dataset: Path, tmp_path: Path) -> None:
    from bilateral_train.diagnose import first_command_errors, tip

    np.testing.assert_allclose(tip(np.zeros(3)), [0.0, 0.135, 0.025])
    for prime in (0, 3):
        out = tmp_path / f"p{prime}.onnx"
        assert main(["train", "--data", str(dataset), "--kind", "sm2sm", "--training", "teacher-forcing",
                     "--epochs", "1", "--layers", "1", "--units", "4", "--window", "20", "--batch", "4",
                     "--prime-steps", str(prime), "--out", str(out)]) == 0
        result = first_command_errors(out, [dataset], steps=3)
        assert result["prime_steps"] == prime and result["sequences"] == 2 * 20
        assert len(result["mean_mm"]) == 3 and all(0 <= m <= w for m, w in zip(result["mean_mm"], result["max_mm"]))
        # The paths start from the recorded tip at t = 0: their difference at a step is at most the mean error.
        command, demo = np.array(result["command_path_mm"]), np.array(result["demonstration_path_mm"])
        assert command.shape == demo.shape == (3, 3)
        assert all(np.linalg.norm(c - d) <= m + 1e-9 for c, d, m in zip(command, demo, result["mean_mm"]))


def test_a_checkpoint_from_before_selection_and_priming_resumes(dataset: Path, tmp_path: Path) -> None:
    r = recipe(dataset, select_every=None, select_split=None, epochs=3)
    assert training.train(r, tmp_path / "m.onnx", tmp_path / "m.pt", True, "test", stop_after=1) is None
    old = load_checkpoint(tmp_path / "m.pt")  # as the trainer wrote it before issue 14
    del old["selection"]
    for key in ("prime_steps", "t0_windows", "window_starts", "select_every", "select_split"):
        del old["recipe"][key]
    torch.save(old, tmp_path / "m.pt")
    record = training.train(r, tmp_path / "m.onnx", tmp_path / "m.pt", True, "test")
    assert record is not None and record["epochs_used"] == 3 and record["selection"] is None
    assert metadata(tmp_path / "m.onnx")["bilateral.selection"] == "validation-loss"


def test_the_scorer_runs_a_private_copy_of_the_system(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A rebuild of target/release during a long training run (cargo replaces the binaries
    one by one) must not fail a scoring run: the scorer copies the system once, at its start."""
    release = tmp_path / "release"
    release.mkdir()
    for name in ("bilateral", *selection.PROCESS_BINARIES):
        (release / name).write_text(f"#!/bin/sh\necho {name}\n")
        (release / name).chmod(0o755)
    monkeypatch.setattr(selection, "ort_dylib_path", lambda: "/nonexistent/libonnxruntime.so")
    scorer = selection.BilateralScorer(binary=release / "bilateral", jobs=1)
    for name in ("bilateral", *selection.PROCESS_BINARIES):
        (release / name).unlink()  # the rebuild removes them
    assert scorer.binary.parent != release
    for name in ("bilateral", *selection.PROCESS_BINARIES):
        assert (scorer.binary.parent / name).read_text().endswith(f"echo {name}\n")
    # A missing process binary is named at once.
    (release / "bilateral").write_text("#!/bin/sh\n")
    (release / "bilateral").chmod(0o755)
    with pytest.raises(SelectionError, match="bilateral-sim"):
        selection.BilateralScorer(binary=release / "bilateral", jobs=1)


def test_a_model_trained_on_some_conditions_declares_them(dataset: Path, tmp_path: Path) -> None:
    # A per-letter writing model is trained with --where letter=A; the synthetic dataset's
    # conditions carry a `phase` key instead.
    out = tmp_path / "phase1.onnx"
    assert main(["train", "--data", str(dataset), "--kind", "s2m", "--training", "teacher-forcing", "--epochs", "1",
                 "--layers", "1", "--units", "4", "--window", "20", "--batch", "4", "--where", "phase=1",
                 "--out", str(out)]) == 0
    meta = contract.check_file(out)  # the whole contract, the new key included
    assert meta["bilateral.conditions"] == "phase=1"
    bad = dict(meta) | {"bilateral.conditions": "phase"}
    with pytest.raises(Exception, match="not key=value"):
        contract.check_metadata(bad, "test")
