"""The safe-brachistochrone command: the arm, the optimal control problem, the experiments.

Each subcommand lives in :mod:`safe_brachistochrone.commands`; this module only
assembles them.
"""

from __future__ import annotations

from collections.abc import Sequence

from cforce.clikit import run_cli
from cforce.errors import CForceError
from safe_brachistochrone.errors import SafeBrachistochroneError

COMMANDS: list[str] = [
    "safe_brachistochrone.commands.arm",
    "safe_brachistochrone.commands.bench",
    "safe_brachistochrone.commands.campaign",
    "safe_brachistochrone.commands.compare",
    "safe_brachistochrone.commands.faults",
    "safe_brachistochrone.commands.reproduce",
    "safe_brachistochrone.commands.simulate",
    "safe_brachistochrone.commands.solve",
    "safe_brachistochrone.commands.table1",
]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``safe-brachistochrone`` console script."""
    return run_cli(
        "safe-brachistochrone",
        __doc__.splitlines()[0],
        COMMANDS,
        argv,
        usage_errors=(SafeBrachistochroneError, CForceError, ValueError, FileNotFoundError),
    )


if __name__ == "__main__":
    raise SystemExit(main())
