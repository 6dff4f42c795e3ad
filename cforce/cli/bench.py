"""``cforce bench``: the C-obstacle and C-force benchmarks (see :mod:`cforce.benchmarks.kit`)."""

from __future__ import annotations

import argparse

from cforce.benchmarks.kit import register_bench_command


def register(subparsers: argparse._SubParsersAction) -> None:
    register_bench_command(subparsers, "cforce", "cforce.benchmarks", default="cobstacle")
