"""``safe-brachistochrone reproduce``: the paper on the shipped defaults, as one report."""

from __future__ import annotations

import argparse
import sys

from cforce.cli.kit import (
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    add_quiet,
    add_subcommand,
    output_folder,
    print_json,
)
from safe_brachistochrone.experiments.reproduce import SECTIONS, reproduce


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_subcommand(
        subparsers,
        "reproduce",
        "reproduce the paper on the shipped defaults: write DIR/report.md, its figures "
        "(PNG) and DIR/results.json",
        "  safe-brachistochrone reproduce --out results\n"
        "  safe-brachistochrone reproduce --out /tmp/quick --quick --json\n"
        "  safe-brachistochrone reproduce --out results --only table1 compare\n",
        run,
    )
    parser.add_argument(
        "--out", required=True, type=output_folder, help="output folder (created if missing)"
    )
    parser.add_argument(
        "--quick", action="store_true", help="small grids and horizons: a minute or two"
    )
    parser.add_argument(
        "--only", nargs="+", metavar="PART", help=f"run only these parts: {', '.join(SECTIONS)}"
    )
    parser.add_argument(
        "--cache-dir",
        default=None,
        help="atlas cache folder (default: $CFORCE_CACHE_DIR or ~/.cache/safe-coexistence)",
    )
    parser.add_argument("--json", action="store_true", help="print results.json's content")
    add_quiet(parser)
    parser.add_argument(
        "--resume",
        action="store_true",
        help="reuse the parts an earlier run saved in OUT/parts (same --quick); run the rest",
    )


def run(args: argparse.Namespace) -> int:
    """Write the report, then print each part's time (or the results' JSON)."""
    results = reproduce(
        args.out,
        quick=args.quick,
        progress=not args.quiet,
        cache_dir=args.cache_dir,
        only=args.only,
        resume=args.resume,
    )
    if args.json:
        print_json(results)
    else:
        for key, sec in results["sections"].items():
            print(f"{key:12s} {sec['seconds']:7.1f} s  {sec['title']}")
        print(f"report: {args.out}/report.md")
    for key, error in results["failures"].items():
        print(f"part {key} failed: {error}", file=sys.stderr)
    if results["interrupted"]:
        print(f"interrupted: the finished parts are in {args.out}; use --resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_FAILED if results["failures"] else EXIT_OK
