"""The safety-performance trade-off curve: optimal time ``T*`` (s) against the injury bound.

The figure is a :class:`matplotlib.figure.Figure` built without pyplot.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

# The points are safe_brachistochrone.experiments.tradeoff.TradeoffPoint's (their ``bound``,
# ``T`` in s and ``success``); the figure reads only those fields.
Points = Sequence[Any]


def tradeoff_figure(points: Points, xlabel: str = "injury bound") -> Figure:
    """``T*`` against the bound (log x); the solves that did not converge marked in red."""
    ok = [p for p in points if math.isfinite(p.T)]
    fig = Figure(figsize=(6, 4))
    ax = fig.add_subplot()
    ax.semilogx([p.bound for p in ok], [p.T for p in ok], "o-")
    bad = [p for p in ok if not p.success]
    if bad:
        ax.semilogx([p.bound for p in bad], [p.T for p in bad], "rx", label="not converged")
        ax.legend()
    ax.set_xlabel(xlabel)
    ax.set_ylabel("optimal time T* (s)")
    ax.set_title("safety-performance trade-off")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return fig


def plot_tradeoff(points: Points, path: str | Path, xlabel: str = "injury bound") -> Path:
    """Save :func:`tradeoff_figure` of ``points`` to ``path``; return the path."""
    tradeoff_figure(points, xlabel).savefig(path)
    return Path(path)
