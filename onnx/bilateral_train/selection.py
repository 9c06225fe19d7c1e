"""Closed-loop model selection (issue 14): a training run's snapshots are scored by running
them through the real system (`bilateral run`, lockstep) on a *selection split* — conditions and
seeds disjoint from the reported validation protocol — and the run ships the snapshot with the
most successful trials (ties: the higher secondary measure, then the lower offline
validation loss), as the paper chose its epochs
"by comparing the performance of the autonomous operation".

The reported protocol (`shared/src/task/condition.rs`, `Task::validation_conditions`, seeds from
1) is mirrored here as PROTOCOL_CONDITIONS so that a split can be checked against it; `check_split`
refuses any split that shares a condition or a seed with it."""

from __future__ import annotations

import atexit
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from .dataset import condition_matches

REPO = Path(__file__).resolve().parents[2]
DEFAULT_BINARY = REPO / "target" / "release" / "bilateral"
ORT_DYLIB_SCRIPT = REPO / "onnx" / "ort-dylib.sh"
# Seeds below this belong to the reported protocol (`bilateral eval` seeds its trials from 1)
# and to the demonstrations (1, 1001); a selection split's seeds start at or above it.
SELECTION_MIN_SEED = 10000
# The task's validation trial length, s (shared::task::Task::validation_duration_s).
VALIDATION_DURATION_S = {"drawing": 3.0, "erasing": 8.0, "writing": 20.0}


class SelectionError(RuntimeError):
    """A selection split that cannot be used, or a closed-loop scoring run that failed."""


class ScoringUnavailable(SelectionError):
    """The system could not give a snapshot its score: trials lost (a process died, or the
    machine was too loaded for a lockstep trial to finish in time) or a run that gave no result
    in time, on every attempt. Not the model's score: the snapshot stays unscored, and training
    goes on."""


# Attempts at scoring a snapshot before it is left unscored, and the pause between them. A
# lockstep trial needs its two processes on two cores at once: behind a build at a higher
# priority (the trainer runs at nice 15) it crawls (measured: an 8 s erasing trial at 1/15 of
# real time behind two nice-0 busy loops, lost at the supervisor's limit), and the next
# attempt may find the machine free again. Lockstep trials are deterministic, so a retry
# gives the same score the first attempt would have.
SCORE_ATTEMPTS = 3
RETRY_PAUSE_S = 60.0


# What the inference process says when it refuses the model itself at its warm-up (the model's
# predictions leave the trained range or are not finite: services/inference, ModelSession::
# warm_up): the snapshot cannot drive the robot, so all its trials fail; any other failure of
# `bilateral run` is the system's and stops the scoring.
MODEL_REFUSED = ("is outside the trained range", "the model produced a non-finite")


def refused_by_inference(output: str) -> bool:
    return "warming up" in output and any(reason in output for reason in MODEL_REFUSED)


def model_refused_mid_trial(lost_reason: str) -> str | None:
    """The inference's refusal line when a trial was lost because the model's own prediction
    left its trained range or was not finite during the trial (the inference process stops,
    as it must): the snapshot drove the robot there, deterministically in lockstep, so the
    trial is a failure of the model, not a lost trial of the system to be scored again."""
    if "inference failed" not in lost_reason:
        return None
    for line in lost_reason.splitlines():
        if "ERROR inference" in line and "refused" in line and any(r in line for r in MODEL_REFUSED):
            return line.strip()
    return None


def _drawing(inclination: float, line: str) -> tuple[str, float, str]:
    return ("drawing", float(inclination), line)


# The reported protocol, as in shared/src/task/condition.rs (Task::validation_conditions).
PROTOCOL_CONDITIONS: dict[str, frozenset[tuple[Any, ...]]] = {
    "drawing": frozenset(_drawing(10 * k, line) for k in range(-3, 9) for line in "ABC"),
    "erasing": frozenset(("erasing", h) for h in (35.0, 45.0, 55.0, 65.0, 75.0)),
    "writing": frozenset(("writing", h, letter) for h in (55.0, 65.0) for letter in "AB"),
}


def parse_condition(task: str, condition: str) -> tuple[Any, ...]:
    """`bilateral run --condition` text → a comparable key (inclination in degrees, heights in
    mm), e.g. ("drawing", -25.0, "A"). Raises SelectionError on a malformed condition."""
    try:
        pairs = dict(part.split("=", 1) for part in condition.split(","))
        if task == "drawing":
            return _drawing(float(pairs["inclination"]), pairs.get("line", "B"))
        if task == "erasing":
            return ("erasing", float(pairs["height"]))
        if task == "writing":
            return ("writing", float(pairs["height"]), pairs["letter"])
    except (KeyError, ValueError) as error:
        raise SelectionError(f"selection condition {condition!r} for {task}: cannot parse ({error})") from error
    raise SelectionError(f"unknown task {task!r}")


@dataclass(frozen=True)
class Split:
    """A named selection split: every condition is run `trials` times, with seeds `seed` …
    `seed + trials - 1` (`bilateral run --seed`: trial i uses seed + i), `duration_s` long."""

    name: str
    task: str
    conditions: tuple[str, ...]
    seed: int
    trials: int
    duration_s: float

    @property
    def seeds(self) -> list[int]:
        return list(range(self.seed, self.seed + self.trials))

    @property
    def size(self) -> int:
        return len(self.conditions) * self.trials

    def restricted(self, where: Sequence[str]) -> Split:
        """The conditions that have every `key=value` of `where` (a per-letter model is
        selected on its own letter)."""
        kept = tuple(c for c in self.conditions if condition_matches(c, where))
        if not kept:
            raise SelectionError(f"selection split {self.name!r}: no condition has {' and '.join(where)}")
        name = self.name if kept == self.conditions else f"{self.name}[{','.join(where)}]"
        return Split(name, self.task, kept, self.seed, self.trials, self.duration_s)

    def describe(self) -> dict[str, Any]:
        return asdict(self) | {"seeds": self.seeds, "size": self.size}


def _split(name: str, task: str, conditions: Sequence[str], seed: int, trials: int) -> Split:
    return Split(name, task, tuple(conditions), seed, trials, VALIDATION_DURATION_S[task])


# Named splits, per task. Drawing: off-grid inclinations (the protocol is every 10° from −30°
# to 80°) on all three lines, more of them at the ends where the pilot's snapshots differed.
# Erasing: between the protocol's heights. Writing: heights the protocol does not use.
SPLITS: dict[str, Split] = {s.name: s for s in (
    _split("drawing-offgrid", "drawing",
           [f"inclination={a},line={line}" for a in (-25, -15, -5, 15, 35, 55, 65, 75) for line in "ABC"],
           seed=10001, trials=2),
    # Weighted to the ends of the range (6 of 8 inclinations beyond the demonstrated 0–40°'s
    # reach), where every closed-loop pick still fails and where seeds differed on the protocol.
    _split("drawing-ends", "drawing",
           [f"inclination={a},line={line}" for a in (-35, -25, -15, -5, 55, 65, 75, 85) for line in "ABC"],
           seed=10001, trials=2),
    _split("drawing-pilot", "drawing",  # the pilot split (36 trials)
           [f"inclination={a},line={line}" for a in (-25, -5, 15, 35, 55, 75) for line in "ABC"],
           seed=10001, trials=2),
    _split("drawing-one", "drawing", ["inclination=-25,line=B"], seed=10001, trials=1),  # smoke test
    _split("erasing-between", "erasing", [f"height={h}" for h in (40, 50, 60, 70)], seed=10001, trials=3),
    _split("writing-between", "writing",
           [f"height={h},letter={letter}" for h in (45, 60, 70) for letter in "AB"], seed=10001, trials=2),
    # Every height the protocol does not use, the demonstrated 35 and 75 mm included: a model
    # can write at one height alone (letter B, seed 2: 55 mm, not 35 or 75), which three
    # heights between the protocol's cannot see; 14 trials a letter tell runs 3 of 30 apart.
    _split("writing-heights", "writing",
           [f"height={h},letter={letter}" for h in (35, 40, 45, 50, 60, 70, 75) for letter in "AB"],
           seed=10001, trials=2),
    # The four heights beside the protocol's 55 and 65 mm, 4 trials each (16 a letter): on
    # writing-between's 6 a single lucky trial decided picks (B seed 3, 400 epochs: a lone 4/6
    # at epoch 140 among 1–2/6 picked, 15/30 on the protocol); a snapshot costs ~4 s per 6.
    _split("writing-near", "writing",
           [f"height={h},letter={letter}" for h in (45, 50, 60, 70) for letter in "AB"],
           seed=10001, trials=4),
)}


def check_split(split: Split) -> None:
    """Refuses a split that shares a condition or a seed with the reported protocol (the
    selection must never see what is reported)."""
    if split.task not in PROTOCOL_CONDITIONS:
        raise SelectionError(f"selection split {split.name!r}: unknown task {split.task!r}")
    if split.trials < 1 or not split.conditions:
        raise SelectionError(f"selection split {split.name!r}: no trials")
    shared = [c for c in split.conditions if parse_condition(split.task, c) in PROTOCOL_CONDITIONS[split.task]]
    if shared:
        raise SelectionError(
            f"selection split {split.name!r} uses reported protocol condition(s) {', '.join(shared)}: "
            "selecting on them would report a chosen result"
        )
    if split.seed < SELECTION_MIN_SEED:
        raise SelectionError(
            f"selection split {split.name!r}: seed {split.seed} < {SELECTION_MIN_SEED} overlaps the "
            "protocol's and the demonstrations' seeds"
        )


def get_split(name: str, task: str, where: Sequence[str] = ()) -> Split:
    """The named split for `task`, restricted to `where`, checked disjoint from the protocol."""
    if name not in SPLITS:
        raise SelectionError(f"--select-split {name!r}: expected one of {sorted(SPLITS)}")
    split = SPLITS[name]
    if split.task != task:
        raise SelectionError(f"--select-split {name!r} is a {split.task} split, the data is {task}")
    split = split.restricted(where) if where else split
    check_split(split)
    return split


# A scorer runs a model file on a split and returns its score (see `score_trials`).
Scorer = Callable[[Path, Split], dict[str, Any]]


def secondary_measure(task: str, summary: dict[str, Any]) -> float:
    """A finer score of one trial in [0, 1] than its success, from its summary.json: drawing the
    line along the ruler edge against the 5 cm needed; erasing the share of reversals in their
    band (of at least as many as required); writing a quarter each: the correct letters in a
    row against those required; the correct letters wherever they begin (the judge's
    `letters_correct_anywhere`: one wrong stroke does not hide the letters after it) against
    the same; the consecutive strokes in the template's order (`strokes_in_order`) against
    at least as many pairs as letters required (a single stroke has no pair, stems drawn
    again and again keep none: what the letter-B models fail at); and the ink inside the
    outline, in proportion to the letters attempted against those required. (Until
    2026-12-23 the ink counted half whatever was written, so one clean stroke and nothing
    else scored about 0.5, near the ceiling of the models that did write letters.)"""
    try:
        if task == "drawing":
            return min(float(summary["line_along_edge_m"]) / 0.05, 1.0)
        if task == "erasing":
            needed = max(int(summary["reversals"]), int(summary["reversals_required"]), 1)
            return int(summary["reversals_in_band"]) / needed
        if task == "writing":
            required = max(int(summary["letters_required"]), 1)
            in_a_row = min(int(summary["letters_correct_in_a_row"]) / required, 1.0)
            anywhere = min(int(summary.get("letters_correct_anywhere", 0)) / required, 1.0)
            pairs = int(summary.get("stroke_pairs", 0))
            order = min(int(summary.get("strokes_in_order", 0)) / max(pairs, required), 1.0)
            attempted = min(int(summary.get("letters_attempted", 0)) / required, 1.0)
            ink = float(summary.get("ink_inside_outline", 0.0)) * attempted
            return 0.25 * (in_a_row + anywhere + order + ink)
    except (KeyError, TypeError, ValueError) as error:
        raise SelectionError(f"a {task} trial summary without its measures ({error})") from error
    raise SelectionError(f"unknown task {task!r}")


def read_trials(task: str, folder: Path, expected: int) -> list[dict[str, Any]]:
    """The trial-NNN/summary.json files `bilateral run` wrote in `folder`. A trial that
    `index.json` lists as lost (a process failed during it: `bilateral run` goes on with the
    next and exits 1) is a failed trial with its reason."""
    lost: dict[str, str] = {}
    index_path = folder / "index.json"
    if index_path.is_file():
        try:
            index = json.loads(index_path.read_text())
            lost = {t["trial"]: t["lost"] for t in index.get("trials", []) if t.get("lost")}
        except (OSError, json.JSONDecodeError, KeyError, TypeError) as error:
            raise SelectionError(f"{index_path}: unreadable ({error})") from error
    trials = []
    for index in range(expected):
        name = f"trial-{index:03d}"
        if name in lost:
            refusal = model_refused_mid_trial(lost[name])
            outcome = {"refused": refusal} if refusal else {"lost": lost[name]}
            trials.append({"condition": None, "seed": None, "success": False, "secondary": 0.0} | outcome)
            continue
        path = folder / name / "summary.json"
        try:
            summary = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as error:
            raise SelectionError(f"{path}: no readable trial summary ({error})") from error
        if not isinstance(summary.get("success"), bool):
            raise SelectionError(f"{path}: field 'success' missing or not a boolean")
        trials.append({
            "condition": summary.get("condition"),
            "seed": summary.get("seed"),
            "success": summary["success"],
            "secondary": secondary_measure(task, summary),
        })
    return trials


def score_trials(trials: Sequence[dict[str, Any]], by_condition: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    refused = [t["refused"] for t in trials if t.get("refused")]
    lost = [t["lost"] for t in trials if t.get("lost")]
    return ({"refused": refused[0]} if refused else {}) | ({"lost": lost} if lost else {}) | {
        "successes": sum(t["success"] for t in trials),
        "trials": len(trials),
        "secondary": sum(t["secondary"] for t in trials) / max(len(trials), 1),
        "per_condition": {c: f"{sum(t['success'] for t in ts)}/{len(ts)}" for c, ts in by_condition.items()},
    }


def ort_dylib_path() -> str:
    """ORT_DYLIB_PATH if set, else what onnx/ort-dylib.sh prints."""
    if os.environ.get("ORT_DYLIB_PATH"):
        return os.environ["ORT_DYLIB_PATH"]
    result = subprocess.run(["bash", str(ORT_DYLIB_SCRIPT)], capture_output=True, text=True, check=False)
    if result.returncode != 0 or not result.stdout.strip():
        raise SelectionError(f"{ORT_DYLIB_SCRIPT} found no onnxruntime library: {result.stderr.strip()}")
    return result.stdout.strip()


#: The processes a lockstep `bilateral run` starts, found beside the `bilateral` executable.
PROCESS_BINARIES = ("bilateral-sim", "bilateral-controller", "bilateral-recorder", "bilateral-inference")


def _private_copy(binary: Path) -> Path:
    """Copies `binary` and the process binaries beside it into a private folder (removed at
    exit) and returns the copy of `binary`. The system a training run is scored against then
    stays the same for the whole run, and a `cargo build` meanwhile — which replaces the files
    in target/release one by one — cannot make a scoring run fail (it did: "cannot start
    recorder … No such file or directory" ended a two-hour job)."""
    folder = Path(tempfile.mkdtemp(prefix="bilateral-select-bin-"))
    atexit.register(shutil.rmtree, folder, True)
    for name in (binary.name, *PROCESS_BINARIES):
        source = binary.parent / name
        if not source.is_file():
            raise SelectionError(f"{source}: the closed-loop selection needs it beside {binary.name} "
                                 "(cargo build --release --bins)")
        shutil.copy2(source, folder / name)
    return folder / binary.name


# `bilateral run`'s exit status when every trial ran but some ended in safe stop or were lost
# (a process failed during it); the trials are in the folder and count as they are.
EXIT_SOME_TRIALS_FAULTED = 1


class BilateralScorer:
    """Scores a model with the real processes: the split's conditions in `jobs` groups, one
    `bilateral run` (lockstep) per group, so each group runs through one set of processes —
    each condition `split.trials` times with the split's seeds, exactly the trials one run per
    condition made; reads every trial-NNN/summary.json."""

    def __init__(self, binary: Path = DEFAULT_BINARY, jobs: int = 2, keep: Path | None = None,
                 attempts: int = SCORE_ATTEMPTS, retry_pause_s: float = RETRY_PAUSE_S) -> None:
        if not binary.is_file() or not os.access(binary, os.X_OK):
            raise SelectionError(
                f"{binary}: the closed-loop selection runs the real system and needs this binary "
                "(cargo build --release --bins)"
            )
        if jobs < 1:
            raise SelectionError(f"--select-jobs must be at least 1, got {jobs}")
        self.jobs, self.keep = jobs, keep
        self.attempts, self.retry_pause_s = max(attempts, 1), retry_pause_s
        self.binary = _private_copy(binary)
        self.env = os.environ | {"ORT_DYLIB_PATH": ort_dylib_path()}

    def _run(self, model: Path, split: Split, conditions: Sequence[str], out: Path) -> list[dict[str, Any]]:
        command = [str(self.binary), "run", "--model", str(model), "--task", split.task]
        for condition in conditions:
            command += ["--condition", condition]
        command += ["--trials", str(split.trials), "--seed", str(split.seed),
                    "--duration-s", f"{split.duration_s:g}", "--out", str(out)]
        expected = len(conditions) * split.trials
        # A trial costs ~0.1 s plus its simulated time / 30; allow far more.
        limit = 120 + 2 * expected * split.duration_s
        try:
            result = subprocess.run(command, env=self.env, capture_output=True, text=True, timeout=limit, check=False)
        except subprocess.TimeoutExpired as error:
            raise ScoringUnavailable(f"{' '.join(command)}: no result after {limit:.0f} s") from error
        if result.returncode not in (0, EXIT_SOME_TRIALS_FAULTED):
            output = result.stderr + result.stdout
            tail = output.strip().splitlines()[-5:]
            if refused_by_inference(output):
                reason = next((line.strip() for line in tail if "warming up" in line), tail[-1] if tail else "")
                return [{"condition": condition, "seed": seed, "success": False, "secondary": 0.0,
                         "refused": reason} for condition in conditions for seed in split.seeds]
            raise SelectionError(f"{' '.join(command)} exited with {result.returncode}: " + " | ".join(tail))
        trials = read_trials(split.task, out, expected)
        planned = [(condition, seed) for condition in conditions for seed in split.seeds]
        for trial, (condition, seed) in zip(trials, planned):
            if trial["seed"] is not None and trial["seed"] != seed:
                raise SelectionError(f"{out}: a trial ran with seed {trial['seed']}, the split says {seed}")
            trial["condition"] = condition
        return trials

    def __call__(self, model: Path, split: Split) -> dict[str, Any]:
        check_split(split)  # whoever made the split: never a reported condition or seed
        started = time.perf_counter()
        problems: list[str] = []
        for attempt in range(1, self.attempts + 1):
            try:
                score = self._score_once(model, split)
            except ScoringUnavailable as error:
                problems.append(str(error))
            else:
                if not score.get("lost"):
                    return score | {"seconds": time.perf_counter() - started, "attempts": attempt}
                problems.append(f"{len(score['lost'])} of {score['trials']} trials lost, the first: {score['lost'][0]}")
            if attempt < self.attempts:
                print(f"warning: scoring {model.name}: attempt {attempt} of {self.attempts} failed "
                      f"({problems[-1]}); again in {self.retry_pause_s:.0f} s", file=sys.stderr, flush=True)
                time.sleep(self.retry_pause_s)
        raise ScoringUnavailable(f"not scored in {self.attempts} attempts: " + " | ".join(problems))

    def _score_once(self, model: Path, split: Split) -> dict[str, Any]:
        work = Path(tempfile.mkdtemp(prefix="bilateral-select-"))
        groups = [list(split.conditions[i::self.jobs]) for i in range(min(self.jobs, len(split.conditions)))]
        try:
            with ThreadPoolExecutor(max_workers=len(groups)) as pool:
                futures = [pool.submit(self._run, model, split, group, work / f"g{i:02d}")
                           for i, group in enumerate(groups)]
                trials = [t for f in futures for t in f.result()]
            if self.keep is not None:
                shutil.copytree(work, self.keep / model.stem, dirs_exist_ok=True)
        finally:
            shutil.rmtree(work, ignore_errors=True)
        by_condition = {c: [t for t in trials if t["condition"] == c] for c in split.conditions}
        return score_trials(trials, by_condition)


# Secondary scores closer than this are a tie (they are means of per-trial fractions; a real
# difference between two snapshots on a 12-trial split is at least ~1e-3).
SECONDARY_TIE = 1e-6


def better(candidate: dict[str, Any], incumbent: dict[str, Any] | None) -> bool:
    """The selection rule: more successful trials; on a tie, the higher secondary measure (how
    close the failures came: with no success anywhere, as in early erasing and writing runs,
    the offline loss alone would pick, and it does not predict closed-loop behaviour); on a tie
    of both, the lower validation loss."""
    if incumbent is None:
        return True
    if candidate["successes"] != incumbent["successes"]:
        return candidate["successes"] > incumbent["successes"]
    secondary, incumbent_secondary = candidate.get("secondary"), incumbent.get("secondary")
    if secondary is not None and incumbent_secondary is not None and abs(secondary - incumbent_secondary) > SECONDARY_TIE:
        return secondary > incumbent_secondary
    return candidate["val_loss"] < incumbent["val_loss"]


def score_report(models: Sequence[Path], split_name: str, where: Sequence[str], scorer: Scorer | None = None,
                 binary: Path = DEFAULT_BINARY, jobs: int = 2, trials: int | None = None,
                 seed: int | None = None) -> str:
    """`python -m bilateral_train score`: every model scored on a named split as training would
    score a snapshot (the same checks: never a reported condition or seed), one line per model
    with its successes, secondary measure and per-condition successes. For ranking finished
    runs on more trials than they were selected on: a wider split, or `trials` per condition
    from `seed` (never below the selection seeds)."""
    from . import contract
    lines = []
    scorer = scorer or BilateralScorer(binary, jobs=jobs)
    for model in models:
        task = contract.check_file(model)["bilateral.task"]
        split = get_split(split_name, task, where)
        if trials is not None or seed is not None:  # more trials, other seeds: checked again
            split = Split(split.name, split.task, split.conditions, seed if seed is not None else split.seed,
                          trials if trials is not None else split.trials, split.duration_s)
            check_split(split)
        score = scorer(model, split)
        conditions = " ".join(f"{c}:{k}" for c, k in score["per_condition"].items())
        lines.append(f"{model.name}: {score['successes']}/{score['trials']} on {split.name} "
                     f"(secondary {score['secondary']:.3f}) | {conditions}")
    return "\n".join(lines)
