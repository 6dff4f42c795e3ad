"""Where the package's data (the ``models/`` folder of the source tree) lives.

The wheel carries ``models/`` as ``cforce/_models``; in a source checkout
``cforce/_models`` is a link to ``models/``. Both are found through
:mod:`importlib.resources`, so the data is found from any working directory.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

from cforce.errors import ModelError


def models_dir() -> Path:
    """The folder holding the robot and scene descriptions (``softarm/``, ``scenes/``)."""
    root = importlib.resources.files("cforce") / "_models"
    return Path(str(root))


def scene_path(name: str) -> Path:
    """Path of a shipped scene TOML, by name (``"default"``) or by file name.

    Raises :class:`cforce.errors.ModelError` listing the shipped scenes when
    ``name`` is not one of them.
    """
    scenes = models_dir() / "scenes"
    candidate = scenes / (name if name.endswith(".toml") else f"{name}.toml")
    if candidate.is_file():
        return candidate
    available = sorted(p.stem for p in scenes.glob("*.toml"))
    raise ModelError(
        f"no shipped scene named {name!r}; available: {', '.join(available)}", name=name
    )
