"""``cforce sim2d``: the 2-D C-space simulation of the paper's Section V, the speed sweep, and
the outcomes over a scenario's declared neighbourhood."""

from __future__ import annotations

import argparse

from cforce.cli.kit import add_quiet, add_subcommand, figure_file, print_json
from cforce.errors import InvalidInputError
from cforce.forces.method import Method
from cforce.plotting.sim2d import plot_runs, plot_sweep
from cforce.sim2d.neighbourhood import DEFAULT_CASES, run_neighbourhood
from cforce.sim2d.scenario import Scenario, load_scenario
from cforce.sim2d.simulation import compare
from cforce.sim2d.sweep import speed_threshold_sweep


def _floats(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from exc


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_subcommand(
        subparsers,
        "sim2d",
        "simulate a point-to-point task in a 2-D C-space with a static or moving elliptic "
        "C-obstacle and a repulsive C-force (paper, Section V)",
        "  cforce sim2d --scenario static --method md\n"
        "  cforce sim2d --scenario moving --method pd --json --plot moving_pd.png\n"
        "  cforce sim2d --scenario moving --method all --plot fig8.png\n"
        "  cforce sim2d --scenario my_scene.toml --method cog --json\n"
        "  cforce sim2d --sweep --plot sweep.png\n"
        "  cforce sim2d --scenario moving --neighbourhood --seed 3 --cases 32 --json\n",
        run,
    )
    parser.add_argument(
        "--scenario",
        default=None,
        help="shipped scenario (static, moving, sweep) or a TOML file path "
        "(default: moving; sweep with --sweep)",
    )
    parser.add_argument(
        "--method",
        default=None,
        choices=[*(m.value for m in Method), "all"],
        help="C-force: static, cog, md, pd, or all (default: md; static for --sweep; all for "
        "--neighbourhood)",
    )
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")
    add_quiet(parser)
    parser.add_argument(
        "--plot", metavar="FILE", help="save a figure (PNG, PDF, SVG) to FILE", type=figure_file
    )
    parser.add_argument(
        "--sweep",
        action="store_true",
        help="sweep the obstacle speed against Delta t and report where the C-force starts to fail",
    )
    parser.add_argument(
        "--neighbourhood",
        action="store_true",
        help="run every C-force over the scenario's declared [neighbourhood] (a Latin "
        "hypercube sample) and report, per method, the fraction of cases that avoid, the "
        "least clearance and the median arrival time",
    )
    parser.add_argument(
        "--cases",
        type=int,
        default=None,
        help=f"cases of the neighbourhood (default {DEFAULT_CASES})",
    )
    parser.add_argument(
        "--seed", type=int, default=None, help="seed of the neighbourhood's sample (default 0)"
    )
    parser.add_argument("--speeds", type=_floats, help="sweep speeds (rad/s), comma-separated")
    parser.add_argument("--delta-ts", type=_floats, help="sweep frame periods (s), comma-separated")


def run(args: argparse.Namespace) -> None:
    scenario = load_scenario(args.scenario or ("sweep" if args.sweep else "moving"))
    if args.sweep and args.neighbourhood:
        raise InvalidInputError("--sweep and --neighbourhood are two modes: choose one")
    if not args.neighbourhood and (args.cases is not None or args.seed is not None):
        raise InvalidInputError("--cases and --seed go with --neighbourhood")
    if args.sweep:
        _run_sweep(args, scenario)
        return
    if args.neighbourhood:
        _run_neighbourhood(args, scenario)
        return
    if args.speeds or args.delta_ts:
        raise InvalidInputError("--speeds and --delta-ts go with --sweep")
    method = args.method or "md"
    results = compare(scenario, Method.parse_many(method))
    metrics = [r.metrics() for r in results.values()]
    if args.plot:
        plot_runs(list(results.values()), args.plot)
    if args.json:
        print_json(metrics[0] if method != "all" else metrics)
        return
    for m in metrics:
        end = (
            "collided"
            if m["collided"]
            else ("reached the target" if m["reached"] else "hit the time limit")
        )
        t = f" at t = {m['time_to_target']:.3f} s" if m["reached"] else ""
        print(
            f"{m['scenario']} / {m['method']}: {end}{t}; "
            f"min clearance {m['min_clearance']:.4f} rad, "
            f"path {m['path_length']:.3f} rad, squared jerk {m['smoothness']:.4g} rad^2/s^5, "
            f"{m['direction_changes']} direction reversals"
        )
    if args.plot:
        print(f"figure saved to {args.plot}")


def _run_sweep(args: argparse.Namespace, scenario: Scenario) -> None:
    method = args.method or "static"
    if method == "all":
        raise InvalidInputError("--sweep takes one method (static, cog, md or pd), not all")
    sweep = speed_threshold_sweep(
        scenario,
        speeds=args.speeds,
        delta_ts=args.delta_ts,
        method=Method.parse(method),
        progress=not args.quiet,
    )
    if args.plot:
        plot_sweep(sweep, args.plot)
    if args.json:
        print_json(sweep.to_dict())
        return
    print(
        f"sweep of scenario {sweep.scenario}, {sweep.method} C-force: "
        "slowest colliding obstacle speed"
    )
    for dt, v in zip(sweep.delta_ts, sweep.threshold, strict=True):
        text = "no collision in the sweep" if v != v else f"{v:.3f} rad/s"
        print(f"  Delta t = {dt:.3f} s: {text}")
    print(
        f"  fit threshold = c / (Delta t + tau): c = {sweep.fit_clearance:.4f} rad, "
        f"tau = {sweep.fit_lag:.4f} s"
    )
    if args.plot:
        print(f"figure saved to {args.plot}")


def _run_neighbourhood(args: argparse.Namespace, scenario: Scenario) -> None:
    if args.speeds or args.delta_ts:
        raise InvalidInputError("--speeds and --delta-ts go with --sweep")
    if args.plot:
        raise InvalidInputError("--neighbourhood draws no figure: drop --plot")
    result = run_neighbourhood(
        scenario,
        cases=DEFAULT_CASES if args.cases is None else args.cases,
        seed=0 if args.seed is None else args.seed,
        methods=Method.parse_many(args.method or "all"),
        progress=not args.quiet,
    )
    if args.json:
        print_json(result.to_dict(rows=True))
        return
    print(
        f"neighbourhood of scenario {result.scenario}: {result.n} cases, seed {result.seed}; "
        + ", ".join(f"{k} in [{lo:g}, {hi:g}]" for k, (lo, hi) in result.ranges.items())
    )
    print(f"  {'method':8s}{'avoid':>8s}{'least clearance':>18s}{'p20 clearance':>16s}"
          f"{'median arrival':>17s}")  # fmt: skip
    for m in result.methods:
        s = result.summary(m)
        t = s["median_arrival_s"]
        arrival = "-" if t is None else f"{t:.3f} s"
        print(
            f"  {m:8s}{100 * s['avoid_fraction']:7.0f}%{s['min_clearance_rad']:+14.4f} rad"
            f"{s['clearance_percentiles_rad']['p20']:+12.4f} rad{arrival:>17s}"
        )
    if "pattern" in (d := result.to_dict()):
        p = d["pattern"]
        print(f"  pattern: {p['statement']} (margin {p['margin_rad']} rad)")
        print(f"  holds in {100 * p['holds_fraction']:.0f}% of the cases")
        if "cog_md_gap_max_rad" in p and p["cog_md_gap_max_rad"] is not None:
            print(
                f"  COG-MD path gap at most {p['cog_md_gap_max_rad']:.4f} rad "
                f"(tolerance {p['path_tolerance_rad']} rad)"
            )
