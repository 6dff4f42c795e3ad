"""The version of the ``safe-coexistence`` distribution, read from its installed metadata.

The one source of the number is ``pyproject.toml``; both :mod:`cforce` and
:mod:`safe_brachistochrone` (and the ``--version`` of both commands) report it
from here.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

DISTRIBUTION = "safe-coexistence"

try:
    __version__: str = version(DISTRIBUTION)
except PackageNotFoundError:  # a source tree on sys.path that was never installed
    __version__ = "0+unknown"
