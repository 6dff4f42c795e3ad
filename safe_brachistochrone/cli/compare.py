"""``safe-brachistochrone compare``: every stiffness law against the safe brachistochrone."""

from __future__ import annotations

import argparse
from dataclasses import replace

from cforce.cli.kit import add_quiet, add_subcommand, output_folder, print_json
from safe_brachistochrone.experiments.compare import CompareScenario, compare_laws
from safe_brachistochrone.plotting.compare import plot_comparison


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_subcommand(
        subparsers,
        "compare",
        "drive MAX, MIN, V-VST, CF-VST and the blended law on one joint as fast as each allows, "
        "beside the "
        "optimal safe brachistochrone: time ratio, largest injury ratio, stiffness distance; and "
        "the vision failing",
        "  safe-brachistochrone compare\n"
        "  safe-brachistochrone compare --json --plot figures/\n"
        "  safe-brachistochrone compare --N 30 --no-sweep --json\n",
        run,
    )
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")
    add_quiet(parser)
    parser.add_argument(
        "--plot",
        metavar="DIR",
        type=output_folder,
        help="save the stiffness/speed/injury plot in DIR",
    )
    parser.add_argument(
        "--K",
        type=float,
        default=CompareScenario.K_sigma,
        help="injury bound sigma |qdot| <= K, N m/s",
    )
    parser.add_argument(
        "--qf", type=float, default=CompareScenario.qf, help="goal angle of the base yaw, rad"
    )
    parser.add_argument(
        "--N", type=int, default=CompareScenario.N, help="intervals of the optimal control problem"
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=CompareScenario.duration,
        metavar="S",
        help="simulated time per law, s",
    )
    parser.add_argument(
        "--physics-dt",
        type=float,
        default=CompareScenario.physics_dt,
        metavar="S",
        help="RK4 step of the joint, s",
    )
    parser.add_argument(
        "--no-sweep", action="store_true", help="skip the sweep over the blended law's gamma"
    )
    parser.add_argument(
        "--no-mpc", action="store_true", help='skip MPC-VST (laws["MPC-VST"] left out)'
    )


def run(args: argparse.Namespace) -> None:
    scenario = replace(
        CompareScenario(),
        K_sigma=args.K,
        qf=args.qf,
        N=args.N,
        duration=args.duration,
        physics_dt=args.physics_dt,
    )
    comparison = compare_laws(
        scenario, gamma_sweep=not args.no_sweep, progress=not args.quiet, mpc=not args.no_mpc
    )
    out = comparison.to_json()
    if args.plot:
        out["plots"] = [str(p) for p in plot_comparison(comparison, args.plot)]
    if args.json:
        print_json(out)
        return
    print(
        f"optimum: T* = {out['T_opt']:.3f} s (K = {scenario.K_sigma} N m/s, {scenario.q0} -> "
        f"{scenario.qf} rad)"
    )
    print(f"{'law':24s}{'T (s)':>8s}{'T/T*':>7s}{'injury':>8s}{'near':>7s}{'sigma RMS':>11s}")
    for name, f in out["laws"].items():
        print(
            f"{name:24s}{f['T']:8.3f}{f['T_ratio']:7.2f}{f['max_injury_ratio']:8.2f}"
            f"{f['max_injury_ratio_near_person']:7.2f}{f['sigma_rms_dev']:11.2f}"
        )
    for row in out["gamma_sweep"]:
        print(
            f"  gamma {row['gamma']:10.4g} (x{row['gamma_fraction']:.2f}): T/T* "
            f"{row['T_ratio']:.2f}, injury near the "
            f"person {row['max_injury_ratio_near_person']:.2f}, vision failed "
            f"{row['max_injury_ratio_vision_failed']:.2f}"
        )
    for path in out.get("plots", []):
        print(f"saved {path}")
