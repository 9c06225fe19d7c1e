"""A seed race (successive halving over training seeds): every seed trains to the round and
pauses there (the schedule still the whole run's), the seeds whose closed-loop score up to the
round is best go on, and a paused run resumed is the uninterrupted one. With a stub scorer per
seed in place of the real system (test_selection.py scores through the real binary)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from bilateral_train import race, train as training
from bilateral_train.budget import table
from bilateral_train.cli import main
from bilateral_train.train import load_checkpoint
from test_selection import EPOCHS, StubScorer, recipe

ROUND = 3


def _run(dataset: Path, folder: Path, seed: int, successes: dict[int, int], pause_at: int | None):
    out = folder / f"seed{seed}.onnx"
    return training.train(recipe(dataset, seed=seed), out, folder / f"seed{seed}.pt", True, "test",
                          scorer=StubScorer(successes), pause_at=pause_at)


def test_the_race_keeps_the_seeds_that_succeed_by_the_round_and_they_train_on_unchanged(
        dataset: Path, tmp_path: Path) -> None:
    # Seed 1 succeeds early; seed 2 would only succeed after the round; seed 3 a little.
    scores = {1: {2: 5}, 2: {5: 9}, 3: {3: 2}}
    for seed, successes in scores.items():
        assert _run(dataset, tmp_path, seed, successes, pause_at=ROUND) is None
        assert not (tmp_path / f"seed{seed}.onnx").exists()  # paused: a checkpoint, no model
        assert load_checkpoint(tmp_path / f"seed{seed}.pt")["epoch"] == ROUND
    # Asked again, a paused run stays paused and trains nothing.
    assert _run(dataset, tmp_path, 1, scores[1], pause_at=ROUND) is None
    assert load_checkpoint(tmp_path / "seed1.pt")["epoch"] == ROUND

    result = race.race([tmp_path / f"seed{s}.pt" for s in scores], ROUND, keep=2)
    assert result["survivors"] == [1, 3]
    rows = {r["seed"]: r for r in result["runs"]}
    assert rows[1]["best"]["epoch"] == 2 and rows[1]["best"]["successes"] == 5
    assert not rows[2]["survives"] and rows[2]["seconds_to_round"] > 0

    # A survivor resumed to the end is the run trained without a pause.
    whole = tmp_path / "whole"
    whole.mkdir()
    uninterrupted = _run(dataset, whole, 1, scores[1], pause_at=None)
    resumed = _run(dataset, tmp_path, 1, scores[1], pause_at=None)
    assert resumed is not None and uninterrupted is not None
    assert [(h["train_loss"], h["lr"]) for h in resumed["history"]] == \
        [(h["train_loss"], h["lr"]) for h in uninterrupted["history"]]
    a, b = load_checkpoint(whole / "seed1.pt")["model"], load_checkpoint(tmp_path / "seed1.pt")["model"]
    assert all(torch.equal(a[k], b[k]) for k in a)

    # A finished run competes with its snapshots up to the round only: seed 2's later 9 does not count.
    assert _run(dataset, tmp_path, 2, scores[2], pause_at=None) is not None
    again = race.race([tmp_path / "seed1.train.json", tmp_path / "seed2.train.json", tmp_path / "seed3.pt"],
                      ROUND, keep=2)
    assert again["survivors"] == [1, 3]

    # The budget counts what the stopped seed cost up to the round.
    out = tmp_path / "writing.race.json"
    race.write(result, out)
    text = table([tmp_path / "seed1.train.json", out])
    assert "seed races: 1 runs stopped at their round" in text
    # … unless its whole run is given too (seed 2 went on to the end above): counted once, there.
    assert "seed races: 0 runs stopped" in table([tmp_path / "seed1.train.json", tmp_path / "seed2.train.json", out])


def test_runs_that_cannot_race_are_refused(dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _run(dataset, tmp_path, 1, {}, pause_at=ROUND) is None
    assert _run(dataset, tmp_path, 2, {}, pause_at=ROUND - 1) is None
    with pytest.raises(race.RaceError, match=r"seed2.pt: at epoch 2, not yet at the race's round \(epoch 3\)"):
        race.race([tmp_path / "seed1.pt", tmp_path / "seed2.pt"], ROUND, keep=1)
    with pytest.raises(race.RaceError, match="seed 1 again"):
        race.race([tmp_path / "seed1.pt", tmp_path / "seed1.pt"], ROUND, keep=1)
    with pytest.raises(race.RaceError, match="no such run"):
        race.race([tmp_path / "seed1.pt", tmp_path / "seed9.pt"], ROUND, keep=1)
    other = training.train(recipe(dataset, seed=3, lr=1e-2), tmp_path / "lr.onnx", tmp_path / "lr.pt", True, "test",
                           scorer=StubScorer({}), pause_at=ROUND)
    assert other is None
    assert main(["race", str(tmp_path / "seed1.pt"), str(tmp_path / "lr.pt"), "--epoch", "3", "--keep", "1"]) == 2
    assert "differs in lr" in capsys.readouterr().err


def test_the_command_prints_the_survivors_for_the_scripts(dataset: Path, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    for seed, successes in {4: {1: 1}, 5: {3: 4}}.items():
        assert _run(dataset, tmp_path, seed, successes, pause_at=ROUND) is None
    out = tmp_path / "r.race.json"
    assert main(["race", str(tmp_path / "seed4.pt"), str(tmp_path / "seed5.pt"), "--epoch", "3", "--keep", "1",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert text.strip().splitlines()[-1] == "survivors: 5"
    assert json.loads(out.read_text())["survivors"] == [5]


def test_a_run_ended_at_an_epoch_is_the_run_paused_there_and_ships_its_pick_so_far(
        dataset: Path, tmp_path: Path) -> None:
    # The best snapshot overall is after the end; the one shipped must be the best up to it.
    successes = {2: 3, 3: 1, 5: 9}
    ended = training.train(recipe(dataset, seed=1), tmp_path / "ended.onnx", tmp_path / "ended.pt", True, "test",
                           scorer=StubScorer(successes), end_at=ROUND)
    assert ended is not None and ended["epochs_used"] == ROUND
    assert ended["selection"]["pick"]["epoch"] == 2
    assert [s["epoch"] for s in ended["selection"]["snapshots"]] == [1, 2, 3]
    assert "ended at epoch 3 of the" in ended["stopped"]

    # Paused at the round, then ended there: the same weights and the same pick, no epoch more.
    assert training.train(recipe(dataset, seed=1), tmp_path / "paused.onnx", tmp_path / "paused.pt", True, "test",
                          scorer=StubScorer(successes), pause_at=ROUND) is None
    again = training.train(recipe(dataset, seed=1), tmp_path / "paused.onnx", tmp_path / "paused.pt", True, "test",
                           scorer=StubScorer(successes), end_at=ROUND)
    assert again is not None and again["epochs_used"] == ROUND
    assert [(h["train_loss"], h["lr"]) for h in again["history"]] == \
        [(h["train_loss"], h["lr"]) for h in ended["history"]]
    assert again["selection"]["pick"] == ended["selection"]["pick"]
    a, b = load_checkpoint(tmp_path / "ended.pt"), load_checkpoint(tmp_path / "paused.pt")
    assert all(torch.equal(a["selection"]["pick"]["state"][k], b["selection"]["pick"]["state"][k])
               for k in a["model"])

    # A finished run ships only as it ended; a run past the end cannot be cut back to it; an
    # end between snapshots is refused; a run ended early is not adopted for the whole run.
    for end_at, what in ((None, "not the whole schedule"), (2, "not --end-at 2")):
        with pytest.raises(training.ConfigError, match=f"ended at epoch 3 .*, {what}"):
            training.train(recipe(dataset, seed=1), tmp_path / "ended.onnx", tmp_path / "ended.pt", True, "test",
                           scorer=StubScorer(successes), end_at=end_at)
    assert training.train(recipe(dataset, seed=1), tmp_path / "part.onnx", tmp_path / "part.pt", True, "test",
                          scorer=StubScorer(successes), pause_at=ROUND) is None
    with pytest.raises(training.ConfigError, match="already trained 3 epochs, past --end-at 2"):
        training.train(recipe(dataset, seed=1), tmp_path / "part.onnx", tmp_path / "part.pt", True, "test",
                       scorer=StubScorer(successes), end_at=2)
    adopted = tmp_path / "adopter"
    adopted.mkdir()
    whole = training.train(recipe(dataset, seed=1), adopted / "whole.onnx", adopted / "whole.pt", True, "test",
                           scorer=StubScorer(successes), adopt_from=tmp_path)
    assert whole is not None and whole["epochs_used"] == EPOCHS  # trained, not the ended runs adopted
    with pytest.raises(training.ConfigError, match="2 finished runs are this recipe"):  # ended.pt, paused.pt
        training.train(recipe(dataset, seed=1), adopted / "short.onnx", adopted / "short.pt", True, "test",
                       scorer=StubScorer(successes), adopt_from=tmp_path, end_at=ROUND)
    with pytest.raises(training.ConfigError, match="not a multiple of --select-every 2"):
        training.train(recipe(dataset, seed=1, select_every=2), tmp_path / "x.onnx", tmp_path / "x.pt", True,
                       "test", scorer=StubScorer(successes), end_at=ROUND)
