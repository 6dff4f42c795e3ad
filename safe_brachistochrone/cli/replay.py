"""``safe-brachistochrone replay``: a result as a 3-D replay in one offline HTML page."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from cforce.cli.kit import CommandFailed, add_quiet, add_subcommand, print_json
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.experiments.table_i import COLUMNS
from safe_brachistochrone.viewer.html import write_replay
from safe_brachistochrone.viewer.replay import Replay
from safe_brachistochrone.viewer.runs import ReplayOf, run_replay


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_subcommand(
        subparsers,
        "replay",
        "write a 3-D replay (arm, person, depth points, C-obstacle, stiffness) as one HTML "
        "page that opens offline; from a saved replay (.npz) or by running an experiment",
        "  safe-brachistochrone replay results/closed_loop_replay.npz --html trial.html\n"
        "  safe-brachistochrone replay --run closed-loop --quick --html trial.html "
        "--save trial.npz\n"
        "  safe-brachistochrone replay --run table1 --column CF-VSTb --html clamp.html\n"
        "  safe-brachistochrone replay --run solution --html optimum.html --json\n"
        "  open the page at a time: trial.html#t=1.5 (s)\n",
        run,
    )
    parser.add_argument(
        "result", nargs="?", type=Path, default=None,
        help="a saved replay (.npz, as reproduce writes closed_loop_replay.npz)",
    )  # fmt: skip
    parser.add_argument(
        "--run", dest="experiment", choices=[m.value for m in ReplayOf], default=None,
        help="run this experiment instead",
    )  # fmt: skip
    parser.add_argument("--quick", action="store_true", help="the experiment's small version")
    parser.add_argument(
        "--column", default="CF-VSTb", choices=COLUMNS, help="Table I's column (--run table1)"
    )
    parser.add_argument("--html", type=Path, required=True, help="the page to write")
    parser.add_argument("--save", type=Path, default=None, help="also save the replay (.npz)")
    parser.add_argument("--json", action="store_true", help="print what was written as JSON")
    add_quiet(parser)


def run(args: argparse.Namespace) -> None:
    """Load or compute the replay, write the page, report it."""
    if (args.result is None) == (args.experiment is None):
        raise InvalidInputError(
            "give either a saved replay RESULT or --run EXPERIMENT, not both or neither",
            name="result", value=str(args.result),
        )  # fmt: skip
    start = time.perf_counter()
    replay = Replay.load(args.result) if args.result is not None else run_replay(
        args.experiment, quick=args.quick, column=args.column, progress=not args.quiet
    )  # fmt: skip
    built = time.perf_counter()
    try:
        path = write_replay(replay, args.html)
    except ImportError as exc:
        raise CommandFailed(str(exc)) from None
    written = {"html": str(path), "bytes": path.stat().st_size}
    if args.save is not None:
        written["saved"] = str(replay.save(args.save))
    summary = {
        "title": replay.title, "frames": replay.n_frames, "duration_s": replay.duration,
        "fps": replay.fps, "depth_points": int(len(replay.points)),
        "cells": int(len(replay.cells)), "result_seconds": built - start,
        "html_seconds": time.perf_counter() - built, **written,
    }  # fmt: skip
    if args.json:
        print_json(summary)
        return
    print(f"{replay.title}\n{replay.n_frames} frames over {replay.duration:.2f} s -> {path} "
          f"({path.stat().st_size / 1e6:.1f} MB)")  # fmt: skip
