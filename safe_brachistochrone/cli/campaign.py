"""``safe-brachistochrone campaign``: randomized intrusions of a person, in closed loop."""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import contextlib
import sys
from dataclasses import replace

from cforce.cli.kit import (
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    add_quiet,
    add_subcommand,
    output_file,
    output_folder,
    print_json,
)
from cforce.forces.method import Method
from safe_brachistochrone.closed_loop.config import (
    LAW_NAMES,
    METHOD_NAMES,
    ClosedLoopConfig,
    ForceMetric,
)
from safe_brachistochrone.control.filter_activity import FilterSettings
from safe_brachistochrone.control.laws import Law
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.experiments.campaign import check_faults, run_campaign
from safe_brachistochrone.experiments.campaign_stats import collision_sentences
from safe_brachistochrone.experiments.torque_mapping import compare_force_metrics, mapping_sentences
from safe_brachistochrone.plotting.campaign import plot_campaign


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_subcommand(
        subparsers,
        "campaign",
        "randomized safety campaign: N intrusions of a person's hand per C-force method and law",
        "  safe-brachistochrone campaign --n 20 --seed 1 --json\n"
        "  safe-brachistochrone campaign --n 200 --speed 0.05 0.2 --run-through \\\n"
        "      --method md --law blended\n"
        "  safe-brachistochrone campaign --n 20 --executor dask --plot out/\n"
        "  safe-brachistochrone campaign --n 10 --method md pd --law blended MAX --quick\n",
        run,
    )
    add_common_arguments(parser)
    parser.add_argument(
        "--method",
        nargs="+",
        default=["static", "md"],
        help="C-force methods: static cog md pd (default static md)",
    )
    parser.add_argument(
        "--law",
        nargs="+",
        default=["blended", "MAX"],
        help="stiffness laws: MAX MIN V-VST CF-VSTa CF-VSTb blended MPC-VST (default blended MAX)",
    )
    parser.add_argument(
        "--speed",
        nargs=2,
        type=float,
        default=(0.05, 2.0),
        metavar=("LO", "HI"),
        help="the person's hand speed is uniform in [LO, HI] m/s (default 0.05 2.0)",
    )
    parser.add_argument(
        "--fault",
        default="none",
        help="inject one sensor fault from 0.3 s on (see the faults command)",
    )
    parser.add_argument(
        "--no-fallback", action="store_true", help="disable the degraded-perception fallback"
    )
    parser.add_argument("--trials", action="store_true", help="include every trial in the JSON")
    parser.add_argument(
        "--force-metric",
        choices=("inertia", "identity", "both"),
        default="identity",
        help="how F_R becomes a torque: identity (the paper's tau = tau_C + F_R, default), "
        "inertia (M(q) F_R / m_ref), or both: the same intrusions under each, compared "
        "(first --method and --law; --journal FILE.jsonl keeps FILE_inertia.jsonl and "
        "FILE_identity.jsonl)",
    )
    parser.add_argument(
        "--run-through",
        action="store_true",
        help="record a failure mode (stall, unreachable target) but go on until the person "
        "has left "
        "(for safety campaigns: every intrusion is seen to its end)",
    )


def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    """Options shared by ``campaign`` and ``faults``."""
    parser.add_argument(
        "--n", type=int, default=20, help="intrusions (per method and law; default 20)"
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of the intrusion distribution and sensor noise"
    )
    parser.add_argument(
        "--executor", choices=("process", "dask"), default="process", help="where trials run"
    )
    parser.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument(
        "--quick", action="store_true", help="a 12^3 grid and shorter runs (for smoke tests)"
    )
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")
    parser.add_argument(
        "--no-filter",
        action="store_true",
        help="run without the safety filter between the law and the actuators (the ablation)",
    )
    add_quiet(parser)
    parser.add_argument(
        "--plot", metavar="DIR", help="write figures (PNG) into DIR", type=output_folder
    )
    parser.add_argument(
        "--journal",
        metavar="FILE",
        type=output_file,
        help="write each finished trial to FILE as it finishes (JSON lines: seed, spec, result)",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue the campaign of --journal FILE: run only the trials it lacks",
    )


@contextlib.contextmanager
def open_executor(kind: str, workers: int):
    """A ``ProcessPoolExecutor`` or a Dask ``LocalCluster``'s executor, closed on exit."""
    if workers < 1:
        raise InvalidInputError(f"--workers must be >= 1, got {workers}")
    if kind == "process":
        with cf.ProcessPoolExecutor(max_workers=workers) as ex:
            yield ex
        return
    try:
        import distributed
    except ImportError as exc:  # pragma: no cover - distributed is in the test extra
        raise InvalidInputError(
            "--executor dask needs the 'distributed' package: pip install 'safe-coexistence[dask]'"
        ) from exc
    with (
        distributed.LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        yield client.get_executor()


def config_for(args: argparse.Namespace) -> ClosedLoopConfig:
    """The closed-loop configuration of the command line (``--quick`` shrinks it)."""
    config = ClosedLoopConfig()
    if getattr(args, "run_through", False):
        config = replace(config, monitor=replace(config.monitor, stop_on_failure=False))
    if getattr(args, "no_filter", False):
        config = replace(config, safety_filter=FilterSettings(enabled=False))
    metric = getattr(args, "force_metric", "identity")
    if metric in ("inertia", "identity"):
        config = replace(config, force=replace(config.force, metric=ForceMetric(metric)))
    return config.quick() if args.quick else config


def methods_and_laws(methods: list[str], laws: list[str]) -> tuple[list[Method], list[Law]]:
    """The C-force methods and stiffness laws named on the command line, as enums.

    Unknown names raise :class:`InvalidInputError` naming them all.
    """
    bad = [m for m in methods if m not in METHOD_NAMES] + [
        law for law in laws if law not in LAW_NAMES
    ]
    if bad:
        raise InvalidInputError(
            f"unknown method or law {bad}; methods: {', '.join(METHOD_NAMES)}; "
            f"laws: {', '.join(LAW_NAMES)}"
        )
    return [Method(m) for m in methods], [Law(law) for law in laws]


def run(args: argparse.Namespace) -> int:
    methods, laws = methods_and_laws(args.method, args.law)
    if args.n < 1:
        raise InvalidInputError(f"--n must be >= 1, got {args.n}")
    check_faults([args.fault])  # in this process, before any worker starts
    if args.force_metric == "both":
        return run_mappings(args, methods[0], laws[0])
    with open_executor(args.executor, args.workers) as executor:
        result = run_campaign(
            args.n,
            seed=args.seed,
            methods=methods,
            laws=laws,
            config=config_for(args),
            executor=executor,
            speed_range=tuple(args.speed),
            fault=args.fault,
            fallback=not args.no_fallback,
            progress=not args.quiet,
            journal=args.journal,
            resume=args.resume,
        )
    out = result.to_json()
    out["executor"] = args.executor
    if not args.trials:
        out.pop("trials")
    if args.plot:
        out["figures"] = [str(p) for p in plot_campaign(result, args.plot)]
    if args.json:
        print_json(out)
    else:
        print_summary(result, args)
    return report_losses(out, args)


def print_summary(result, args: argparse.Namespace) -> None:
    """The campaign's summary as text: totals, speed bins, distances, forces, collisions."""
    s = result.summary
    print(
        f"campaign: {args.n} intrusions x {len(args.method)} methods x {len(args.law)} laws, "
        f"seed {args.seed}, "
        f"{args.executor} executor, {result.wall_time_s:.1f} s"
    )
    print(
        f"  collisions {s['collisions']} of {s['n_trials']}; completed {s['completed']}; "
        f"outcomes {s['outcomes']}"
    )
    for row in s["collision_rate_by_speed"]:
        print(
            f"  speed {row['lo']:.1f}-{row['hi']:.1f} m/s: {row['collisions']}/{row['n']} collided"
        )
    md = s["min_distance_m"]
    print(
        f"  min true distance: median {md['q50']:.3f} m, 5 % {md['q05']:.3f} m, "
        f"min {md['q00']:.3f} m"
    )
    if s["peak_force_N"]["count"]:
        pf = s["peak_force_N"]
        print(
            f"  peak contact force over {pf['count']} contacts: median {pf['q50']:.0f} N, "
            f"max {pf['q100']:.0f} N"
        )
    for key, group in s["results"].items():
        print(
            f"  {key}: collisions {group['collisions']}, "
            f"completed {group['completed']}/{group['n_trials']}"
        )
    for line in collision_sentences(s["collisions_explained"]):
        print(f"  {line}" if line else "")


def run_mappings(args: argparse.Namespace, method: Method, law: Law) -> int:
    """``--force-metric both``: the same intrusions under each torque mapping, compared."""
    with open_executor(args.executor, args.workers) as executor:
        cmp = compare_force_metrics(
            args.n, args.seed, method.value, law.value, config=config_for(args),
            executor=executor, speed_range=tuple(args.speed), progress=not args.quiet,
            journal=args.journal, resume=args.resume,
        )  # fmt: skip
    if args.json:
        print_json(cmp)
    else:
        print(
            f"torque mapping: {args.n} intrusions, seed {args.seed}, {method.value}/{law.value}, "
            f"hand speed {args.speed[0]:g}-{args.speed[1]:g} m/s"
        )
        for line in mapping_sentences(cmp):
            print(f"  {line}")
    failed = sum(m["failed"] for m in cmp["metrics"].values())
    return EXIT_FAILED if failed else 0


def report_losses(out: dict, args: argparse.Namespace) -> int:
    """Say on stderr what did not finish: exit 130 after an interrupt, 1 after failed trials."""
    kept = f"; the finished trials are in {args.journal}" if args.journal else ""
    if out["interrupted"]:
        how = "--resume" if args.journal else "--journal FILE (and later --resume)"
        print(
            f"interrupted: the summary covers the finished trials{kept}; use {how}", file=sys.stderr
        )
        return EXIT_INTERRUPTED
    if out["failures"]:
        first = out["failures"][0]
        print(
            f"{len(out['failures'])} trial(s) failed{kept}; first: {first['key']} "
            f"(seed {first['seed']}): {first['error']}",
            file=sys.stderr,
        )
        return EXIT_FAILED
    return 0
