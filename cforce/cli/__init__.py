"""The cforce command: depth-map C-obstacles, C-force simulations and benchmarks.

Each subcommand lives in the modules of :mod:`cforce.cli`; this module only assembles them.
"""

from __future__ import annotations

from collections.abc import Sequence

from cforce.cli.kit import run_cli

COMMANDS: list[str] = [
    "cforce.cli.bench",
    "cforce.cli.map",
    "cforce.cli.sim2d",
]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``cforce`` console script."""
    return run_cli(
        "cforce",
        __doc__.splitlines()[0],
        COMMANDS,
        argv,
    )


if __name__ == "__main__":
    raise SystemExit(main())
