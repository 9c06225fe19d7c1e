"""Natural-language task strings, one per task and condition.

LeRobot keys episodes to a task *prompt* (``meta/tasks.parquet``); language-conditioned
policies read it, so it says in words what the robot does and under which condition
(``inclination=20,line=B`` becomes "the ruler inclined 20°, reference line B").
"""

from __future__ import annotations

TASK_PHRASES = {
    "drawing": "draw a line along the ruler",
    "erasing": "erase the pencil line with the eraser, rubbing back and forth",
    "writing": "write the letter on the paper",
}

CONDITION_PHRASES = {
    "inclination": "the ruler inclined {}°",
    "line": "reference line {}",
    "height": "the paper {} mm high",
    "letter": "the letter {}",
}


def task_text(task: str, condition: str) -> str:
    """``"draw a line along the ruler (the ruler inclined 20°, reference line B)"``."""
    phrase = TASK_PHRASES.get(task, f"do the {task} task")
    parts = [_condition_phrase(p) for p in condition.split(",") if p.strip()]
    if task == "writing":
        letters = [
            p.split("=", 1)[1].strip() for p in condition.split(",") if p.startswith("letter=")
        ]
        if letters:
            phrase = f"write the letter {letters[0]} on the paper"
            parts = [p for p in parts if not p.startswith("the letter ")]
    return f"{phrase} ({', '.join(parts)})" if parts else phrase


def _condition_phrase(pair: str) -> str:
    """One ``key=value`` in words; an unknown key is kept as it is."""
    key, sep, value = pair.strip().partition("=")
    if not sep or key not in CONDITION_PHRASES:
        return pair.strip()
    return CONDITION_PHRASES[key].format(value.strip())
