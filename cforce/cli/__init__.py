"""The cforce command: depth-map C-obstacles, C-force simulations and benchmarks.

Each subcommand lives in the modules of :mod:`cforce.cli`; this module only assembles them:
``cforce map`` evaluates the C-obstacle of the paper's Section II-A (Eq. 2) for a
scene, ``cforce sim2d`` runs the C-force simulations of Sections III and V,
``cforce bench`` the benchmarks of :mod:`cforce.benchmarks`. The pieces shared
with ``safe-brachistochrone`` (exit codes, JSON output) are in :mod:`cforce.cli.kit`.
"""

from __future__ import annotations

from collections.abc import Sequence

from cforce.cli.kit import run_cli

__all__ = ["COMMANDS", "EXAMPLES", "main"]

COMMANDS: list[str] = [
    "cforce.cli.bench",
    "cforce.cli.map",
    "cforce.cli.sim2d",
]


EXAMPLES = (
    "  cforce map --out results/map            # the default scene's C-obstacle (Eq. 2)\n"
    "  cforce sim2d --scenario moving --method all --plot fig8.png\n"
    "  cforce sim2d --sweep --json --quiet     # JSON alone, no progress on stderr\n"
    "  cforce bench cobstacle --quick\n"
    "  cforce COMMAND --help                   # each command's options and examples\n"
)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``cforce`` console script."""
    return run_cli("cforce", __doc__.splitlines()[0], COMMANDS, argv, examples=EXAMPLES)


if __name__ == "__main__":
    raise SystemExit(main())
