"""Shared fixtures: synthetic sets in tmp_path and a helper that runs the command line."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # dataset/python: the package, without PYTHONPATH
sys.path.insert(0, str(HERE))  # synthetic.py

from bilateral_export.cli import main  # noqa: E402, I001
from synthetic import make_set  # noqa: E402

Export = Callable[..., tuple[int, str, str]]


@pytest.fixture
def demo_set(tmp_path: Path) -> Path:
    """Three demonstrations, the second lost (listed without a folder): two episodes."""
    return make_set(tmp_path, "demos", trials=3, lost=(1,))


@pytest.fixture
def auto_set(tmp_path: Path) -> Path:
    """Two autonomous runs of a model (index.json has 'model')."""
    return make_set(tmp_path, "runs", trials=2, autonomous=True)


@pytest.fixture
def export(capsys: pytest.CaptureFixture[str]) -> Export:
    """``export("lerobot", out, set, ..., "--rate-hz", "50")`` -> (status, stdout, stderr)."""

    def run(fmt: str, out: Path, *args: object) -> tuple[int, str, str]:
        status = main(["--format", fmt, "--out", str(out), *map(str, args)])
        captured = capsys.readouterr()
        return status, captured.out, captured.err

    return run
