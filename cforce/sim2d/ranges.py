"""The parameters a scenario's neighbourhood may vary, and the check of their ranges.

A scenario file declares its neighbourhood in a ``[neighbourhood]`` table, one
``name = [low, high]`` per parameter of :data:`PARAMETERS` (see
``models/scenes/sim2d/*.toml``); :mod:`cforce.sim2d.neighbourhood` samples
it and runs every C-force on each sample.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from cforce.errors import InvalidInputError

PARAMETERS: dict[str, str] = {
    "t_ref": "s, when the obstacle's centre is at its declared centre",
    "speed": "rad/s, the obstacle's speed along its line of motion",
    "delta_t": "s, the frame period, rounded to a multiple of the control period dt",
    "K_S_scale": "factor on the static gain K_S",
    "K_scale": "factor on every method's velocity gain K",
    "center_x": "rad, first coordinate of the obstacle's centre at t_ref",
    "center_y": "rad, second coordinate of the obstacle's centre at t_ref",
}
"""Name of each parameter a neighbourhood may vary, with its unit and meaning."""


def check_ranges(ranges: Mapping[str, object]) -> dict[str, tuple[float, float]]:
    """``ranges`` as ``name -> (low, high)`` floats, or :class:`InvalidInputError`.

    Each name must be one of :data:`PARAMETERS` and each range two finite
    numbers with ``low <= high``; the scale factors, ``delta_t`` and ``speed``
    must be positive.
    """
    out: dict[str, tuple[float, float]] = {}
    for name, value in ranges.items():
        if name not in PARAMETERS:
            raise InvalidInputError(
                f"[neighbourhood] names unknown parameter {name!r}; known: {', '.join(PARAMETERS)}",
                name=name,
            )
        pair = np.asarray(value, dtype=float).reshape(-1) if _numeric(value) else None
        if pair is None or pair.size != 2 or not np.all(np.isfinite(pair)) or pair[0] > pair[1]:
            raise InvalidInputError(
                f"[neighbourhood] {name} must be [low, high], finite, low <= high; got {value!r}",
                name=name,
                value=value,
            )
        if name not in ("t_ref", "center_x", "center_y") and pair[0] <= 0:
            raise InvalidInputError(
                f"[neighbourhood] {name} must be positive, got {value!r}", name=name, value=value
            )
        out[name] = (float(pair[0]), float(pair[1]))
    return out


def _numeric(value: object) -> bool:
    """Whether ``value`` is a list or tuple of real numbers (not bools)."""
    return isinstance(value, list | tuple) and all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value
    )
