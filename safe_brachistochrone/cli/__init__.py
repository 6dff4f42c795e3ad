"""The safe-brachistochrone command: the arm, the optimal control problem, the experiments.

Each subcommand lives in the modules of :mod:`safe_brachistochrone.cli`; this module only
assembles them.
"""

from __future__ import annotations

from collections.abc import Sequence

from cforce.cli.kit import run_cli

COMMANDS: list[str] = [
    "safe_brachistochrone.cli.arm",
    "safe_brachistochrone.cli.bench",
    "safe_brachistochrone.cli.campaign",
    "safe_brachistochrone.cli.compare",
    "safe_brachistochrone.cli.faults",
    "safe_brachistochrone.cli.replay",
    "safe_brachistochrone.cli.reproduce",
    "safe_brachistochrone.cli.simulate",
    "safe_brachistochrone.cli.solve",
    "safe_brachistochrone.cli.table1",
]


EXAMPLES = (
    "  safe-brachistochrone reproduce --out results      # the whole paper: report.md\n"
    "  safe-brachistochrone reproduce --out r > log 2>&1 # the log shows each part as it ends\n"
    "  safe-brachistochrone solve --safety linear:K=60 --json\n"
    "  safe-brachistochrone table1 --json --quiet\n"
    "  safe-brachistochrone replay --run closed-loop --quick --html trial.html\n"
    "  safe-brachistochrone COMMAND --help                # each command's options and examples\n"
)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``safe-brachistochrone`` console script."""
    return run_cli(
        "safe-brachistochrone", __doc__.splitlines()[0], COMMANDS, argv, examples=EXAMPLES
    )


if __name__ == "__main__":
    raise SystemExit(main())
