"""Benchmark plumbing shared by the benchmarks of ``cforce`` and ``safe_brachistochrone``.

A benchmark is a module in a ``benchmarks`` package with a docstring (its
first line is the help text) and ``run(quick: bool = False) -> dict``. The dict
holds its figures, each speed figure beside the baseline measured in the same
run and their ratio: machines here are shared and noisy, so absolute times
carry little and ratios are what the goals are checked on. The ``bench``
subcommand that finds and runs them is :mod:`cforce.cli.bench`.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def median_time(fn: Callable[[], object], repeat: int = 7, number: int = 1) -> float:
    """Median wall time of ``fn()`` in seconds over ``repeat`` runs of ``number`` calls."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - start) / number)
    return statistics.median(times)


def median_cpu_time(fn: Callable[[], object], repeat: int = 7, number: int = 1) -> float:
    """Median CPU time of this process for ``fn()`` in seconds (as :func:`median_time`).

    On a shared machine the wall time of a short call counts the waits for a
    core; the CPU time counts the call's own work, as on one free core.
    """
    times = []
    for _ in range(repeat):
        start = time.process_time()
        for _ in range(number):
            fn()
        times.append((time.process_time() - start) / number)
    return statistics.median(times)
