"""``safe-brachistochrone table1``: the paper's Table I in simulation (Sec. VI-A)."""

from __future__ import annotations

import argparse
from dataclasses import replace

from cforce.cli.kit import add_quiet, add_subcommand, output_folder, print_json
from safe_brachistochrone.control.filter_activity import FilterSettings
from safe_brachistochrone.experiments.table_i import (
    COLUMNS,
    PAPER_TABLE_I,
    Table1Setup,
    ratios_to_max,
)
from safe_brachistochrone.experiments.table_i_mpc import (
    MPC_COLUMN,
    mpc_column_figures,
    table1_with_mpc,
)
from safe_brachistochrone.plotting.table1 import plot_table1


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_subcommand(
        subparsers,
        "table1",
        "simulate Table I: overshoot and mean error of a free step, peak force and 3 s impulse "
        "of a clamped collision, for MAX, MIN, V-VST, CF-VSTa and CF-VSTb; their ratios to MAX "
        "beside the paper's, and the paper's pattern claim by claim",
        "  safe-brachistochrone table1\n"
        "  safe-brachistochrone table1 --json --plot figures/\n"
        "  safe-brachistochrone table1 --free-duration 2 --json\n"
        "  safe-brachistochrone table1 --laws MAX V-VST MPC-VST --json\n",
        run,
    )
    parser.add_argument(
        "--laws",
        nargs="+",
        default=list(COLUMNS),
        choices=[*COLUMNS, MPC_COLUMN],
        metavar="LAW",
        help=f"columns, in order (default the paper's: {' '.join(COLUMNS)}; {MPC_COLUMN} is "
        "opt-in)",
    )
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")
    add_quiet(parser)
    parser.add_argument(
        "--plot", metavar="DIR", help="save the Fig. 9 and Fig. 10 plots in DIR", type=output_folder
    )
    parser.add_argument(
        "--free-duration",
        type=float,
        default=Table1Setup.free_duration,
        metavar="S",
        help=f"length of the free run, s (default {Table1Setup.free_duration})",
    )
    parser.add_argument(
        "--clamp-window",
        type=float,
        default=Table1Setup.clamp_window,
        metavar="S",
        help=f"impulse window after the impact, s (default {Table1Setup.clamp_window})",
    )
    parser.add_argument(
        "--physics-dt",
        type=float,
        default=Table1Setup.physics_dt,
        metavar="S",
        help=f"simulator step, s (default {Table1Setup.physics_dt}; 1 ms must be a multiple)",
    )
    parser.add_argument(
        "--no-paper", action="store_true", help="leave the paper's numbers out of the JSON"
    )
    parser.add_argument(
        "--filter",
        action="store_true",
        help="put the safety filter (V-VST's bound) between every law and the actuators: "
        "the ablation; off by default, as in the paper",
    )


PAPER_RATIOS = ratios_to_max(PAPER_TABLE_I)


def paper_value(table: dict, key: str, column: str, fmt: str) -> str:
    """The paper's figure of ``column`` formatted, or a dash for a column not in the paper."""
    return fmt.format(table[key][column]) if column in table[key] else f"{'-':>8s}"


def run(args: argparse.Namespace) -> None:
    setup = replace(
        Table1Setup(),
        free_duration=args.free_duration,
        clamp_window=args.clamp_window,
        physics_dt=args.physics_dt,
        safety_filter=FilterSettings(enabled=args.filter),
    )
    result = table1_with_mpc(setup, columns=args.laws, progress=not args.quiet)
    out = result.to_json(with_paper=not args.no_paper)
    if MPC_COLUMN in result.columns:
        out["mpc"] = mpc_column_figures(result)
    if args.plot:
        out["plots"] = [str(p) for p in plot_table1(result, args.plot)]
    if args.json:
        print_json(out)
        return
    rows = [
        ("Overshoot %", "overshoot_pct", "{:8.2f}"),
        ("Mean error (rad)", "mean_error_rad", "{:8.3f}"),
        ("Peak force (N)", "peak_force_N", "{:8.1f}"),
        ("Impulse 3 s (N s)", "impulse_3s_Ns", "{:8.2f}"),
    ]
    columns = out["columns"]
    print(f"{'simulated':18s}" + "".join(f"{c:>9s}" for c in columns))
    for label, key, fmt in rows:
        print(f"{label:18s}" + "".join(" " + fmt.format(out[key][c]) for c in columns))
    print(f"{'paper (real arm)':18s}")
    for label, key, fmt in rows:
        print(
            f"{label:18s}" + "".join(" " + paper_value(PAPER_TABLE_I, key, c, fmt) for c in columns)
        )
    ratios = out.get("ratio_to_MAX", {})
    for label, key in (("Peak force / MAX", "peak_force_N"), ("Impulse / MAX", "impulse_3s_Ns")):
        if key not in ratios:
            continue
        print(f"{label:18s}" + "".join(f" {ratios[key][c]:8.3f}" for c in columns) + "  simulated")
        paper = "".join(" " + paper_value(PAPER_RATIOS, key, c, "{:8.3f}") for c in columns)
        print(f"{'':18s}" + paper + "  paper")
    for claim in out["pattern"]:
        print(f"- {claim['sentence']}")
    for path in out.get("plots", []):
        print(f"saved {path}")
