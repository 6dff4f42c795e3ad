"""``safe-brachistochrone faults``: each depth-sensor fault, with and without the fallback."""

from __future__ import annotations

import argparse

from cforce.cli.kit import add_subcommand, print_json
from safe_brachistochrone.cli.campaign import (
    add_common_arguments,
    config_for,
    methods_and_laws,
    open_executor,
    report_losses,
)
from safe_brachistochrone.closed_loop.faults import FAULT_NAMES
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.experiments.campaign import check_faults, run_fault_study
from safe_brachistochrone.plotting.campaign import plot_fault_study


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_subcommand(
        subparsers,
        "faults",
        "sensor faults (blackout, stale frames, dropouts, noise, latency): collisions and "
        "peak force "
        "with and without the fallback",
        "  safe-brachistochrone faults --n 10 --json\n"
        "  safe-brachistochrone faults --fault blackout dropout20 --n 20 --plot out/\n",
        run,
    )
    add_common_arguments(parser)
    parser.add_argument(
        "--fault",
        nargs="+",
        default=[f for f in FAULT_NAMES],
        help=f"faults to run (default all: {' '.join(FAULT_NAMES)})",
    )
    parser.add_argument("--method", default="md", help="C-force method (default md)")
    parser.add_argument(
        "--law", default="blended", help="stiffness law, as campaign's --law (default blended)"
    )
    parser.add_argument(
        "--speed",
        nargs=2,
        type=float,
        default=(0.05, 1.0),
        metavar=("LO", "HI"),
        help="the person's hand speed is uniform in [LO, HI] m/s (default 0.05 1.0)",
    )
    parser.add_argument(
        "--start", type=float, default=0.3, help="time the fault starts, s (default 0.3)"
    )
    parser.add_argument("--trials", action="store_true", help="include every run in the JSON")


def run(args: argparse.Namespace) -> int:
    (method,), (law,) = methods_and_laws([args.method], [args.law])
    if args.n < 1:
        raise InvalidInputError(f"--n must be >= 1, got {args.n}")
    check_faults(args.fault, args.start)  # in this process, before any worker starts
    with open_executor(args.executor, args.workers) as executor:
        study = run_fault_study(
            args.n,
            seed=args.seed,
            faults=args.fault,
            method=method,
            law=law,
            config=config_for(args),
            executor=executor,
            speed_range=tuple(args.speed),
            fault_start=args.start,
            progress=not args.quiet,
            journal=args.journal,
            resume=args.resume,
        )
    study["executor"] = args.executor
    if not args.trials:
        study.pop("trials")
    if args.plot:
        study["figures"] = [str(p) for p in plot_fault_study(study, args.plot)]
    if args.json:
        print_json(study)
        return report_losses(study, args)
    print(
        f"faults: {args.n} intrusions each, seed {args.seed}, method {args.method}, "
        f"law {args.law}, "
        f"fault from {args.start} s; {study['wall_time_s']:.1f} s"
    )
    print(
        f"  {'fault':18s} {'fallback: coll  peak N  detect s':34s} "
        f"{'no fallback: coll  peak N':28s}"
    )
    for name, entry in study["faults"].items():
        fb, nf = entry["fallback"], entry["no_fallback"]
        det = fb["detection_delay_s"]["q100"]
        det_s = "-" if det is None else f"{det:.3f}"
        print(
            f"  {name:18s} {fb['collisions']:14d} {fb['max_peak_force_N']:7.0f} {det_s:>9s}   "
            f"{nf['collisions']:15d} {nf['max_peak_force_N']:7.0f}"
        )
    print(f"  ISO/TS 15066 hand transient limit: {study['iso_hand_limit_N']:.0f} N")
    return report_losses(study, args)
