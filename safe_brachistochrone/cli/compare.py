"""``safe-brachistochrone compare``: every stiffness law against the safe brachistochrone."""

from __future__ import annotations

import argparse
from dataclasses import replace

from cforce.cli.kit import add_quiet, add_subcommand, output_folder, print_json
from safe_brachistochrone.control.filter_activity import FilterSettings
from safe_brachistochrone.experiments.cascade import Approach
from safe_brachistochrone.experiments.compare import CompareScenario, compare_laws
from safe_brachistochrone.plotting.compare import plot_comparison


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_subcommand(
        subparsers,
        "compare",
        "drive MAX, MIN, V-VST, CF-VST and the blended law on one joint as fast as each allows, "
        "each beside its own optimal safe brachistochrone (its stiffness range, the McKibben "
        "capacity, the same simulator and clock): time ratios, the gap's factors, largest injury "
        "ratio, stiffness distance; and the vision failing",
        "  safe-brachistochrone compare\n"
        "  safe-brachistochrone compare --json --plot figures/\n"
        "  safe-brachistochrone compare --N 40 --no-sweep --json\n"
        "  safe-brachistochrone compare --approach linear --no-sweep\n",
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
        "--approach",
        default=CompareScenario.approach.value,
        choices=[m.value for m in Approach],
        help="the cascade's final approach: ptos (time-optimal, default) or linear (the "
        "earlier 6 1/s approach)",
    )
    for flag, text in (
        ("--no-sweep", "skip the sweep over the blended law's gamma"),
        ("--no-filter", "run without the safety filter between the laws and the joint"),
        ("--no-mpc", 'skip MPC-VST (laws["MPC-VST"] left out)'),
    ):
        parser.add_argument(flag, action="store_true", help=text)


def run(args: argparse.Namespace) -> None:
    scenario = replace(
        CompareScenario(),
        K_sigma=args.K,
        qf=args.qf,
        N=args.N,
        duration=args.duration,
        physics_dt=args.physics_dt,
        safety_filter=FilterSettings(enabled=not args.no_filter),
        approach=Approach.parse(args.approach),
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
        f"T*({out['T_opt_ideal_problem']}) = {out['T_opt_ideal']:.3f} s (K = "
        f"{scenario.K_sigma} N m/s, {scenario.q0} -> {scenario.qf} rad, settling within "
        f"{scenario.reach_tol} rad)"
    )
    print(
        f"{'law':22s}{'T (s)':>7s}{'T* (s)':>8s} {'T* problem':31s}{'T/T*':>6s}{'ideal':>7s}"
        f"{'capac.':>7s}{'floor':>7s}{'contr.':>7s}{'injury':>7s}"
    )
    for name, f in out["laws"].items():
        g = f["gap"]
        print(
            f"{name:22s}{f['T']:7.3f}{f['T_opt']:8.3f} {f['T_opt_problem']:31s}{f['T_ratio']:6.2f}"
            f"{f['T_ratio_ideal']:7.2f}{g['torque_capacity']:7.2f}{g['stiffness_floor']:7.2f}"
            f"{g['controller']:7.2f}{f['max_injury_ratio']:7.2f}"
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
