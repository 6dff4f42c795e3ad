"""``bench``: find and run the benchmark modules of a package (``cforce bench`` and the like).

A benchmark is a module of a ``benchmarks`` package as described in
:mod:`cforce.benchmarks.kit`; this module discovers them and adds the
subcommand. A benchmark that reports ``meets_goal: False`` (at any level of
its figures) makes the command exit with code 1 after printing every figure,
unless ``--allow-missed-goal`` is given; ``--quick`` runs judge no goal (their
sizes are too small for the goal to mean anything).
"""

from __future__ import annotations

import argparse
import importlib
import json
import pkgutil
from types import ModuleType

from cforce.cli.kit import CommandFailed, add_subcommand, print_json, to_jsonable
from cforce.errors import InvalidInputError


def discover(package: str) -> dict[str, ModuleType]:
    """The benchmark modules of ``package``, by name: those that define ``run``."""
    pkg = importlib.import_module(package)
    modules = {
        info.name: importlib.import_module(f"{package}.{info.name}")
        for info in pkgutil.iter_modules(pkg.__path__)
        if not info.name.startswith("_")
    }
    return {name: mod for name, mod in modules.items() if callable(getattr(mod, "run", None))}


def register_bench_command(
    subparsers: argparse._SubParsersAction, prog: str, package: str, default: str | None
) -> None:
    """Add ``bench [NAME ...] [--quick] [--json]`` running the benchmarks of ``package``."""
    names = sorted(discover(package))
    default_names = [default] if default in names else names
    parser = add_subcommand(
        subparsers,
        "bench",
        "run benchmarks and print their figures with ratios against a baseline measured "
        "in the same run",
        f"  {prog} bench --json\n  {prog} bench {' '.join(names[:2])} --quick\n",
        lambda args: _run(args, package),
    )
    parser.add_argument(
        "names",
        nargs="*",
        default=default_names,
        metavar="NAME",
        help=f"benchmarks to run: {', '.join(names)} or all (default: {', '.join(default_names)})",
    )
    parser.add_argument(
        "--quick", action="store_true", help="small sizes, for a smoke test (no goal is judged)"
    )
    parser.add_argument(
        "--allow-missed-goal",
        action="store_true",
        help="exit 0 even when a benchmark misses its goal (meets_goal: False); default exit 1",
    )
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")


def _run(args: argparse.Namespace, package: str) -> None:
    modules = discover(package)
    names = sorted(modules) if "all" in args.names else list(dict.fromkeys(args.names))
    unknown = [n for n in names if n not in modules]
    if unknown or not names:
        raise InvalidInputError(
            f"unknown benchmark(s) {unknown}; available: {', '.join(sorted(modules)) or 'none'}",
            name="names",
            value=args.names,
        )
    results = {name: modules[name].run(quick=args.quick) for name in names}
    out = results[names[0]] if len(names) == 1 else results
    if args.json:
        print_json(out)
    else:
        for name, figures in results.items():
            print(f"[{name}]")
            for key, value in to_jsonable(figures).items():  # plain numbers, not numpy reprs
                shown = json.dumps(value) if isinstance(value, dict | list) else value
                print(f"  {key}: {shown}")
    missed = missed_goals(results)
    if missed and not (args.quick or args.allow_missed_goal):
        raise CommandFailed(f"goal missed by {', '.join(missed)} (see meets_goal above)")


def missed_goals(figures: dict, where: str = "") -> list[str]:
    """The dotted names of the figure groups whose ``meets_goal`` is ``False``."""
    missed = [where or "benchmark"] if figures.get("meets_goal") is False else []
    for key, value in figures.items():
        if isinstance(value, dict):
            missed += missed_goals(value, f"{where}.{key}" if where else str(key))
    return missed


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``cforce bench``: the C-obstacle and C-force benchmarks of :mod:`cforce.benchmarks`."""
    register_bench_command(subparsers, "cforce", "cforce.benchmarks", default="cobstacle")
