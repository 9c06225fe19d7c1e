"""The command line: ``python -m bilateral_export --format … --out OUT_DIR SET_DIR …``.

User errors end in one line, ``bilateral export: error: …`` naming the file or option, and
exit status 2 (argparse's status for bad usage too); never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from .act import write_act
from .episodes import ExportPlan, build_plan
from .errors import ExportError
from .lerobot import write_lerobot
from .output import check_out, discard, publish, staging_dir, write_sidecars
from .robomimic import write_robomimic

PROG = "bilateral export"
EXIT_USER_ERROR = 2

Writer = Callable[[ExportPlan, Path], dict[str, Any]]
WRITERS: dict[str, Writer] = {
    "lerobot": write_lerobot,
    "robomimic": write_robomimic,
    "act": write_act,
}


def parser() -> argparse.ArgumentParser:
    """The argument parser (its usage errors also exit 2 with ``bilateral export: error:``)."""
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Export recorded trial sets (bilateral teleop / run) to LeRobot v3.0, "
        "robomimic HDF5 or ACT HDF5, driven by each set's schema.json.",
    )
    p.add_argument("--format", required=True, choices=sorted(WRITERS), help="output layout")
    p.add_argument(
        "--out", required=True, type=Path, metavar="OUT_DIR", help="output folder (new or empty)"
    )
    p.add_argument(
        "--rate-hz",
        type=int,
        metavar="HZ",
        help="frames per second; must divide the control rate (default: the control rate, "
        "1000 Hz; 50 keeps every 20th record)",
    )
    p.add_argument(
        "--fps", type=int, metavar="HZ", help="the same as --rate-hz (LeRobot's name for it)"
    )
    p.add_argument(
        "--force", action="store_true", help="replace OUT_DIR if it holds a previous export"
    )
    p.add_argument(
        "--schema",
        type=Path,
        metavar="FILE",
        help="schema.json for sets recorded before sets carried their own (bilateral export "
        "passes its binaries' schema)",
    )
    p.add_argument("sets", nargs="+", type=Path, metavar="SET_DIR", help="set folders")
    return p


def rate_from(args: argparse.Namespace) -> int | None:
    """The requested rate from --rate-hz or --fps (they must agree when both are given)."""
    if args.rate_hz is not None and args.fps is not None and args.rate_hz != args.fps:
        raise ExportError(f"--rate-hz {args.rate_hz} and --fps {args.fps} disagree; give one")
    return args.rate_hz if args.rate_hz is not None else args.fps


def run(args: argparse.Namespace) -> str:
    """Plans, writes into a staging folder, publishes; returns the summary line."""
    check_out(args.out, args.force, args.sets)
    plan = build_plan(args.sets, rate_from(args), args.schema)
    for note in plan.notes():
        print(f"{PROG}: note: {note}", file=sys.stderr)
    staging = staging_dir(args.out)
    try:
        written = WRITERS[args.format](plan, staging)
        write_sidecars(staging / "meta" if args.format == "lerobot" else staging, plan, written)
        publish(staging, args.out)
    except BaseException:
        discard(staging)
        raise
    frames = sum(written.get("frames", []))
    return (
        f"wrote {len(plan.episodes)} episodes ({frames} frames at {plan.rate_hz} Hz, action = "
        f"{plan.features.action.role}) from {len(plan.sets)} set(s) to {args.out} "
        f"({args.format})"
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = parser().parse_args(argv)
    try:
        print(run(args))
    except ExportError as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return EXIT_USER_ERROR
    except OSError as e:
        where = f"{e.filename}: " if e.filename else ""
        print(f"{PROG}: error: {where}{e.strerror or e}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; nothing written to {args.out}", file=sys.stderr)
        return 130
    return 0
