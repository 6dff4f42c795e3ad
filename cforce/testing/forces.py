"""Obvious, slow implementations of the C-force pieces: the references of tests and benchmarks.

Each does the plainest thing (a Python loop over every occupied cell, a
breadth-first flood fill) so that the fast paths of :mod:`cforce.forces` can be
checked against them and benchmarked as a ratio to them.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from cforce.grid import CGrid


def occupied_centres(occupied: NDArray[np.bool_], grid: CGrid) -> NDArray[np.float64]:
    """The centres (rad) of the occupied cells, shape ``(k, N)``: the obvious per-frame work."""
    return grid.centers[np.flatnonzero(occupied.reshape(-1))]


def static_force_loop(
    centres: NDArray[np.float64],
    q: NDArray[np.float64],
    K_S: float,
    radius: float,
    magnitude: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    min_distance: float,
) -> NDArray[np.float64]:
    """``F_RS(q)`` by a plain loop over every occupied cell centre (paper, Section III)."""
    f = [0.0] * len(q)
    for c in centres:
        diff = [float(qk - ck) for qk, ck in zip(q, c, strict=True)]
        r = math.sqrt(sum(d * d for d in diff))
        if r > radius or r == 0.0:
            continue
        m = float(magnitude(np.array([max(r, min_distance)]))[0])
        for k, d in enumerate(diff):
            f[k] += m * d / r
    return K_S * np.array(f)


def label_bfs(occupied: NDArray[np.bool_]) -> tuple[NDArray[np.int32], int]:
    """Connected components with full (face, edge and corner) connectivity by flood fill."""
    shape = occupied.shape
    labels = np.zeros(shape, dtype=np.int32)
    steps = [s for s in np.ndindex(*(3,) * len(shape)) if any(v != 1 for v in s)]
    steps = [tuple(v - 1 for v in s) for s in steps]
    n = 0
    for start in zip(*np.nonzero(occupied), strict=True):
        if labels[start]:
            continue
        n += 1
        labels[start] = n
        queue = deque([start])
        while queue:
            cell = queue.popleft()
            for s in steps:
                nb = tuple(c + d for c, d in zip(cell, s, strict=True))
                if (
                    all(0 <= v < m for v, m in zip(nb, shape, strict=True))
                    and occupied[nb]
                    and not labels[nb]
                ):
                    labels[nb] = n
                    queue.append(nb)
    return labels, n


def centroids_loop(labels: NDArray[np.int32], n: int, grid: CGrid) -> NDArray[np.float64]:
    """Centres of gravity (rad) of clusters ``1..n`` by a loop over the cells."""
    sums = np.zeros((n, grid.ndim))
    counts = np.zeros(n)
    for idx in zip(*np.nonzero(labels), strict=True):
        lab = labels[idx] - 1
        sums[lab] += grid.center(idx)
        counts[lab] += 1
    return sums / counts[:, None]


def _near(
    centres: NDArray[np.float64], q: NDArray[np.float64], radius: float
) -> list[NDArray[np.float64]]:
    out = []
    for c in centres:
        r = math.sqrt(sum(float(qk - ck) ** 2 for qk, ck in zip(q, c, strict=True)))
        if 0.0 < r <= radius:
            out.append(c)
    return out


def pd_force_loop(
    centres_prev: NDArray[np.float64],
    centres_now: NDArray[np.float64],
    dt: float,
    q: NDArray[np.float64],
    K_S: float,
    K: float,
    radius: float,
    magnitude: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    min_distance: float,
    min_interval: float = 0.0,
) -> NDArray[np.float64]:
    """PD C-force ``F_RS(t) + K (F_RS(t) - F_RS(t - dt)) / max(dt, min_interval)`` by two
    plain loops (``dt``, ``min_interval`` in s)."""
    now = static_force_loop(centres_now, q, K_S, radius, magnitude, min_distance)
    before = static_force_loop(centres_prev, q, K_S, radius, magnitude, min_distance)
    return now + K * (now - before) / max(dt, min_interval)


def md_force_loop(
    centres_prev: NDArray[np.float64],
    centres_now: NDArray[np.float64],
    dt: float,
    q: NDArray[np.float64],
    qdot: NDArray[np.float64],
    K_S: float,
    K: float,
    radius: float,
    magnitude: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    min_distance: float,
) -> NDArray[np.float64]:
    """MD C-force (Section III-C, as in :mod:`cforce.forces.md`, ``approach_only``) by loops."""
    F = static_force_loop(centres_now, q, K_S, radius, magnitude, min_distance)
    near = _near(centres_now, q, radius)
    before = _near(centres_prev, q, radius)
    if not near:
        return F
    V = sum((q - c) / np.linalg.norm(q - c) for c in near) / len(near)
    closing = -np.asarray(qdot, dtype=float)
    if before:
        closing = (np.mean(near, axis=0) - np.mean(before, axis=0)) / dt + closing
    s = float(closing @ V)
    return F + K * s * V if s > 0 else F


def cog_force_loop(
    centres: NDArray[np.float64],
    cell_labels: NDArray[np.int32],
    cogs: NDArray[np.float64],
    velocities: NDArray[np.float64],
    q: NDArray[np.float64],
    qdot: NDArray[np.float64],
    K_S: float,
    K: float,
    radius: float,
    magnitude: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    min_distance: float,
) -> NDArray[np.float64]:
    """Cluster C-force (Eqs. 3 and 4, ``approach_only``, ``relative``) by loops.

    ``cell_labels[i]`` is the cluster (1-based) of ``centres[i]``; ``cogs`` and
    ``velocities`` are indexed by label - 1.
    """
    F = static_force_loop(centres, q, K_S, radius, magnitude, min_distance)
    clusters = set()
    for c, lab in zip(centres, cell_labels, strict=True):
        r = math.sqrt(sum(float(qk - ck) ** 2 for qk, ck in zip(q, c, strict=True)))
        if 0.0 < r <= radius:
            clusters.add(int(lab))
    for lab in sorted(clusters):
        d = q - cogs[lab - 1]
        n = float(np.linalg.norm(d))
        if n == 0:
            continue
        I = d / n
        s = float(velocities[lab - 1] @ I) - float(np.asarray(qdot) @ I)
        if s > 0:
            F = F + K * s * I
    return F
