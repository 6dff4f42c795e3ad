"""``safe-brachistochrone bench``: simulator, optimiser and filter benchmarks."""

from __future__ import annotations

import argparse

from cforce.cli.bench import register_bench_command


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``safe-brachistochrone bench``: the modules of :mod:`safe_brachistochrone.benchmarks`."""
    register_bench_command(
        subparsers, "safe-brachistochrone", "safe_brachistochrone.benchmarks", default=None
    )
