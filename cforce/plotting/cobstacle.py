"""Pictures of a depth image and of a C-obstacle (3-D cells and slices), saved to files.

Each picture is a :class:`matplotlib.figure.Figure` built without pyplot and written to a
file; nothing is shown.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.figure import Figure
from numpy.typing import ArrayLike

from cforce.errors import InvalidInputError
from cforce.grid import CGrid


def _save(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` at 110 dpi and return the path."""
    out = Path(path)
    fig.savefig(out, dpi=110)
    return out


def plot_depth(depth: ArrayLike, path: str | Path, title: str = "observed depth") -> Path:
    """Save a depth image (m) as a picture: grey shades near to far, white = nothing seen
    (``inf``), red = invalid (``NaN`` or 0)."""
    d = np.asarray(depth, dtype=float)
    finite = np.isfinite(d) & (d > 0)
    fig = Figure(figsize=(6.4, 5.2))
    ax = fig.add_subplot()
    shown = np.ma.masked_where(~finite, d)
    cmap = colormaps["viridis_r"].with_extremes(bad="white")
    image = ax.imshow(shown, cmap=cmap, interpolation="nearest")
    invalid = np.isnan(d) | (d == 0)
    if invalid.any():
        rows, cols = np.nonzero(invalid)
        ax.scatter(cols, rows, s=4, c="red", marker="s", label="invalid (NaN/0)")
        ax.legend(loc="lower right", fontsize=8)
    fig.colorbar(image, ax=ax, label="depth (m)", shrink=0.8)
    ax.set_title(title)
    ax.set_xlabel("u (column, px)")
    ax.set_ylabel("v (row, px)")
    fig.tight_layout()
    return _save(fig, path)


def _axis_names(grid: CGrid, names: Sequence[str] | None) -> list[str]:
    if names is None:
        return [f"q{k} (rad)" for k in range(grid.ndim)]
    if len(names) != grid.ndim:
        raise InvalidInputError(f"{len(names)} axis names for a {grid.ndim}-D grid")
    return [f"{n} (rad)" for n in names]


def plot_c_obstacle_3d(
    occupied: ArrayLike,
    grid: CGrid,
    path: str | Path,
    names: Sequence[str] | None = None,
    title: str = "C-obstacle",
) -> Path:
    """Save the occupied cells of a 3-D grid as a scatter of cell centres (coloured by q2)."""
    occ = np.asarray(occupied, dtype=bool)
    if grid.ndim != 3 or occ.shape != grid.shape:
        raise InvalidInputError(
            f"needs a 3-D grid and occupancy of its shape; got {grid.shape}, {occ.shape}"
        )
    labels = _axis_names(grid, names)
    pts = grid.centers[occ.reshape(-1)]
    fig = Figure(figsize=(6.4, 5.6))
    ax = fig.add_subplot(projection="3d")
    if len(pts):
        size = max(2.0, 4000.0 / max(grid.shape) ** 2)
        ax.scatter(
            pts[:, 0],
            pts[:, 1],
            pts[:, 2],
            c=pts[:, 2],
            cmap="plasma",
            s=size,
            marker="s",
            alpha=0.6,
        )
    for k, setter in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
        setter(grid.lower[k], grid.upper[k])
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_zlabel(labels[2])
    ax.set_title(f"{title}: {int(occ.sum())} of {occ.size} cells")
    fig.tight_layout()
    return _save(fig, path)


def plot_c_obstacle_slices(
    occupied: ArrayLike,
    grid: CGrid,
    path: str | Path,
    names: Sequence[str] | None = None,
    n_slices: int = 8,
    title: str = "C-obstacle slices",
) -> Path:
    """Save slices of a 3-D C-obstacle: the (q0, q1) plane at ``n_slices`` values of q2."""
    occ = np.asarray(occupied, dtype=bool)
    if grid.ndim != 3 or occ.shape != grid.shape:
        raise InvalidInputError(
            f"needs a 3-D grid and occupancy of its shape; got {grid.shape}, {occ.shape}"
        )
    labels = _axis_names(grid, names)
    picks = np.unique(
        np.linspace(0, grid.shape[2] - 1, min(n_slices, grid.shape[2])).round().astype(int)
    )
    cols = min(4, len(picks))
    rows = int(np.ceil(len(picks) / cols))
    fig = Figure(figsize=(3.0 * cols, 2.9 * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    extent = (grid.lower[0], grid.upper[0], grid.lower[1], grid.upper[1])
    for ax, k in zip(axes.flat, picks, strict=False):
        ax.imshow(
            occ[:, :, k].T,
            origin="lower",
            extent=extent,
            cmap="Greys",
            vmin=0,
            vmax=1,
            interpolation="nearest",
            aspect="auto",
        )
        ax.set_title(f"{labels[2].split(' ')[0]} = {grid.axes[2][k]:+.2f} rad", fontsize=9)
        ax.set_xlabel(labels[0], fontsize=8)
        ax.set_ylabel(labels[1], fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(picks) :]:
        ax.axis("off")
    fig.suptitle(f"{title} (black: occupied)")
    fig.tight_layout()
    return _save(fig, path)
