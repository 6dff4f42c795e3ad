"""Small shared pieces of the command-line tools (``cforce`` and ``safe-brachistochrone``).

Exit codes mean the same in every command: 0 success, 1 a failed solve or
check, 2 bad usage or bad input (the message names the bad value). Bad input is
exactly the error tree of :mod:`cforce.errors` (which holds
:mod:`safe_brachistochrone.errors` too) and argparse's own errors; any other
exception is a bug and propagates with its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import sys
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from cforce._version import __version__
from cforce.errors import CForceError

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2

USAGE_ERRORS: tuple[type[Exception], ...] = (
    CForceError,
    argparse.ArgumentError,
    argparse.ArgumentTypeError,
    OSError,
)
"""The exceptions a command turns into exit code 2: bad input, never a bug.

The error tree of both packages (:class:`~cforce.errors.CForceError`), argparse's
own errors, and :class:`OSError`: a file or folder named on the command line
that cannot be read or written (``--plot`` into a missing folder, say)."""


class CommandFailed(Exception):
    """Raised by a command whose solve or check failed (exit code 1)."""


def to_jsonable(obj: Any) -> Any:
    """Turn numpy scalars and arrays, tuples and non-finite floats into plain JSON values.

    ``NaN`` and infinities become ``null``: JSON has no spelling for them.
    """
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.bool_ | bool):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating | float):
        value = float(obj)
        return value if math.isfinite(value) else None
    return obj


def print_json(obj: Any) -> None:
    """Print ``obj`` as one JSON document on standard output."""
    json.dump(to_jsonable(obj), sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def run_cli(
    prog: str,
    description: str,
    command_modules: Sequence[str],
    argv: Sequence[str] | None,
) -> int:
    """Build an argparse tool from command modules and run it.

    Each module in ``command_modules`` defines ``register(subparsers)``, which
    adds its subparser and sets ``run=callable(args) -> int | None`` as a
    default. The exceptions of :data:`USAGE_ERRORS` exit with code 2 and their
    message; :class:`CommandFailed` exits with code 1; any other exception
    propagates (a bug, shown with its traceback).
    """
    parser = argparse.ArgumentParser(
        prog=prog,
        description=description,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--version", action="version", version=f"{prog} {__version__}",
        help="print the version of the safe-coexistence distribution and exit",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in command_modules:
        importlib.import_module(name).register(sub)
    args = parser.parse_args(argv)
    run: Callable[[argparse.Namespace], int | None] | None = getattr(args, "run", None)
    if run is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        code = run(args)
    except CommandFailed as exc:
        print(f"{prog} {args.command}: failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except USAGE_ERRORS as exc:
        print(f"{prog} {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    return EXIT_OK if code is None else int(code)


def add_subcommand(
    subparsers: argparse._SubParsersAction,
    name: str,
    help: str,
    examples: str,
    run: Callable[[argparse.Namespace], int | None],
) -> argparse.ArgumentParser:
    """Add a subcommand whose ``--help`` ends with usage examples."""
    parser = subparsers.add_parser(
        name,
        help=help,
        description=help,
        epilog="examples:\n" + examples,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.set_defaults(run=run)
    return parser
