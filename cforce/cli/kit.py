"""Small shared pieces of the command-line tools (``cforce`` and ``safe-brachistochrone``).

Exit codes mean the same in every command: 0 success, 1 a failed solve or
check, 2 bad usage or bad input (the message names the bad value). Bad input is
exactly the error tree of :mod:`cforce.errors` (which holds
:mod:`safe_brachistochrone.errors` too) and argparse's own errors; any other
exception is a bug and propagates with its traceback.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import json
import math
import os
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backend_bases import FigureCanvasBase

from cforce._version import __version__
from cforce.errors import CForceError

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 128 + 2  # a run stopped by SIGINT (Ctrl-C) after saving what finished
EXIT_BROKEN_PIPE = 128 + 13  # what a shell reports for a program ended by SIGPIPE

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
    """Turn numpy scalars and arrays, tuples, paths and non-finite floats into plain JSON values.

    ``NaN`` and infinities become ``null``: JSON has no spelling for them.
    """
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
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


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Help pages as written (examples keep their lines), each option with its default.

    An option whose help does not already name its default gets
    ``(default: ...)``; flags (default ``False``) and options without a default
    (``None``) are left as they are.
    """

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        default = action.default
        positional_required = not action.option_strings and action.nargs not in ("?", "*")
        if (
            "default" in text.lower()
            or default is None
            or default is False
            or default is argparse.SUPPRESS
            or positional_required
        ):
            return action.help
        return f"{text} (default: %(default)s)"


def build_parser(
    prog: str, description: str, command_modules: Sequence[str], examples: str = ""
) -> argparse.ArgumentParser:
    """The argparse tool of ``command_modules`` (see :func:`run_cli`); ``examples`` end its help."""
    parser = argparse.ArgumentParser(
        prog=prog,
        description=description,
        epilog="examples:\n" + examples if examples else None,
        formatter_class=HelpFormatter,
    )
    parser.add_argument(
        "--version",
        action="version",
        version=f"{prog} {__version__}",
        help="print the version of the safe-coexistence distribution and exit",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in command_modules:
        importlib.import_module(name).register(sub)
    return parser


def run_cli(
    prog: str,
    description: str,
    command_modules: Sequence[str],
    argv: Sequence[str] | None,
    examples: str = "",
) -> int:
    """Build an argparse tool from command modules and run it.

    Each module in ``command_modules`` defines ``register(subparsers)``, which
    adds its subparser and sets ``run=callable(args) -> int | None`` as a
    default; ``examples`` (lines of usage) end the tool's own ``--help``. The
    exceptions of :data:`USAGE_ERRORS` exit with code 2 and their message;
    :class:`CommandFailed` exits with code 1; a closed standard output
    (``... --json | head``) ends the command quietly with code 141, as SIGPIPE
    would; any other exception propagates (a bug, shown with its traceback).
    """
    parser = build_parser(prog, description, command_modules, examples)
    args = parser.parse_args(argv)
    run: Callable[[argparse.Namespace], int | None] | None = getattr(args, "run", None)
    if run is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        code = run(args)
    except BrokenPipeError:
        # The reader of standard output left (``cforce ... --json | head``): stop
        # quietly, as a program killed by SIGPIPE would, and keep Python's final
        # flush from raising again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except CommandFailed as exc:
        print(f"{prog} {args.command}: failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except USAGE_ERRORS as exc:
        print(f"{prog} {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    return EXIT_OK if code is None else int(code)


def add_quiet(parser: argparse.ArgumentParser) -> None:
    """Add ``--quiet``: no progress on standard error (see :mod:`cforce.progress`).

    Without it a long command reports its progress on standard error: a bar on
    a terminal, plain lines with the elapsed and the remaining time otherwise;
    standard output carries only the command's result (its JSON with ``--json``).
    """
    parser.add_argument("--quiet", action="store_true", help="print no progress on standard error")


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
        formatter_class=HelpFormatter,
    )
    parser.set_defaults(run=run)
    return parser


def _writable_folder(folder: Path, value: str) -> None:
    """Raise ``ArgumentTypeError`` unless ``folder`` (or its nearest existing ancestor,
    where the command creates it) is a folder that a file can be created in."""
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise argparse.ArgumentTypeError(f"{value!r}: {str(probe)!r} is a file, not a folder")
    try:
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as exc:
        reason = exc.strerror or errno.errorcode.get(exc.errno or 0, str(exc))
        raise argparse.ArgumentTypeError(
            f"{value!r}: cannot write into {str(probe)!r}: {reason}"
        ) from None


def output_folder(value: str) -> Path:
    """argparse type of an output folder (``--out``, ``--plot DIR``), checked before any work.

    The folder may be missing (the command creates it, with its parents); it must
    not be a file, and the folder or its nearest existing ancestor must be writable.
    """
    path = Path(value).expanduser()
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{value!r} is a file, not a folder")
    _writable_folder(path, value)
    return path


def figure_file(value: str) -> Path:
    """argparse type of a figure file (``--plot FILE``), checked before any work.

    The name must end in a format matplotlib writes (``.png``, ``.pdf``, ``.svg``,
    ...), must not be an existing folder (give a file name inside it), and its
    folder must exist and be writable.
    """
    path = Path(value).expanduser()
    if path.is_dir():
        raise argparse.ArgumentTypeError(
            f"{value!r} is a folder; name a file in it, such as {str(path / 'figure.png')!r}"
        )
    formats = FigureCanvasBase.get_supported_filetypes()
    if path.suffix.lower().lstrip(".") not in formats:
        raise argparse.ArgumentTypeError(
            f"{value!r}: the file name must end in a figure format: "
            + ", ".join(f".{f}" for f in sorted(formats))
        )
    return output_file(value)


def output_file(value: str) -> Path:
    """argparse type of an output file (``--journal FILE``), checked before any work.

    It must not be an existing folder, and its folder must exist and be writable.
    """
    path = Path(value).expanduser()
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{value!r} is a folder; name a file in it")
    folder = path.parent
    if not folder.is_dir():
        what = "is a file, not a folder" if folder.exists() else "does not exist"
        raise argparse.ArgumentTypeError(f"{value!r}: the folder {str(folder)!r} {what}")
    _writable_folder(folder, value)
    return path
