"""Repulsive C-forces (static, COG, MD, PD): ``force()`` and ``observe()`` against obvious loops.

Setting (all measured in one run): a 32^3 grid over ``[-pi, pi]^3`` (0.196 rad
cells; ``quick``: 16^3), a C-obstacle made of two overlapping ellipsoids
(a few thousand cells, the size of a person's arm in a 3-dof C-space) that
translates by about one cell per frame, a configuration ``q`` a third of a
cell outside its surface, cut-off radius three cell widths.

Figures per method (``static``, ``cog``, ``md``, ``pd``):

* ``<m>_force_us``: median time of one ``force(q, qdot, t)`` call, after two
  frames; ``<m>_force_loop_us``: the obvious implementation
  (:mod:`cforce.testing.forces`: a Python loop over every occupied cell, per
  frame needed); ``<m>_force_speedup``: their ratio.
* ``<m>_observe_ms``: median time of ``observe(frame, t)``;
  ``<m>_observe_loop_ms``: the obvious per-frame work (the list of occupied
  cell centres the loop needs; for ``cog`` also a breadth-first flood fill and
  a loop for the centres of gravity); ``<m>_observe_speedup``.
* ``<m>_agrees``: the fast and loop forces agree to 1e-12 (relative to the
  force's size) at the benchmark's ``q``.

``goals_met``: every ``force_us <= 100`` and ``observe_ms <= 5`` (the real-time goals).
"""

from __future__ import annotations

import numpy as np

from cforce.benchmarks.kit import median_time
from cforce.forces import COGCForce, MDCForce, PDCForce, StaticCForce
from cforce.grid import CGrid
from cforce.testing.forces import (
    centroids_loop,
    cog_force_loop,
    label_bfs,
    md_force_loop,
    occupied_centres,
    pd_force_loop,
    static_force_loop,
)

GOALS = {"force_us": 100.0, "observe_ms": 5.0}
"""The real-time goals, per method: at most these."""


def blob(grid: CGrid, shift: float) -> np.ndarray:
    """Two overlapping ellipsoids (rad), moved by ``shift`` rad along the first axis."""
    c = grid.centers
    a = (((c - [0.3 + shift, 0.2, -0.3]) / [1.8, 1.4, 1.2]) ** 2).sum(axis=1) <= 1
    b = (((c - [-0.9 + shift, 1.0, 0.4]) / [1.0, 1.1, 1.2]) ** 2).sum(axis=1) <= 1
    return (a | b).reshape(grid.shape)


def _loop_reference(name, f, frames, grid, dt, q, qdot, K_S, K, radius):
    """The obvious implementation of ``f.force(q, qdot, t)`` at the last frame, as a callable."""
    prev_c, now_c = occupied_centres(frames[1], grid), occupied_centres(frames[2], grid)
    law, floor = f.magnitude, f.min_distance
    if name == "static":
        return lambda: static_force_loop(now_c, q, K_S, radius, law, floor)
    if name == "pd":
        return lambda: pd_force_loop(prev_c, now_c, dt, q, K_S, K, radius, law, floor)
    if name == "md":
        return lambda: md_force_loop(prev_c, now_c, dt, q, qdot, K_S, K, radius, law, floor)
    flat = np.flatnonzero(frames[-1].reshape(-1))
    labels = f._labels.reshape(f._padded_shape)[f._inner].reshape(-1)[flat]
    cogs, vels = f.cluster_cogs, f.cluster_velocities
    return lambda: cog_force_loop(now_c, labels, cogs, vels, q, qdot, K_S, K, radius, law, floor)


def _time_observe(name, f, frames, grid, dt, quick: bool) -> tuple[float, float]:
    """Median ``observe()`` time of a fresh copy of ``f`` and of the obvious per-frame work, s."""
    # observe(): alternate two frames on a fresh object, so each call does the full work.
    g = type(f)(grid, **_kwargs(f))
    state = {"t": 0.0, "k": 0}

    def observe() -> None:
        state["t"] += dt
        state["k"] ^= 1
        g.observe(frames[state["k"]], state["t"])

    observe()
    obs_s = median_time(observe, repeat=7, number=3 if quick else 10)
    if name == "cog":

        def obs_loop():
            labels, m = label_bfs(frames[1])
            centroids_loop(labels, m, grid)
            return occupied_centres(frames[1], grid)
    else:

        def obs_loop():
            return occupied_centres(frames[1], grid)

    obs_loop_s = median_time(obs_loop, repeat=3 if name == "cog" else 7, number=1)
    return obs_s, obs_loop_s


def _measure(name, f, frames, grid, dt, q, qdot, K_S, K, radius, quick: bool) -> dict:
    """The figures of one method (see the module docstring), ``goals_met`` as ``_goal``."""
    for k, fr in enumerate(frames):
        f.observe(fr, k * dt)
    t_now = (len(frames) - 1) * dt
    fast = f.force(q, qdot, t_now)
    loop = _loop_reference(name, f, frames, grid, dt, q, qdot, K_S, K, radius)
    ref = loop()
    out: dict = {}
    out[f"{name}_agrees"] = bool(
        np.allclose(fast, ref, rtol=0, atol=1e-12 * max(1.0, np.abs(ref).max()))
    )
    force_s = median_time(lambda: f.force(q, qdot, t_now), repeat=7, number=50 if quick else 300)
    loop_s = median_time(loop, repeat=5, number=1 if quick else 3)
    obs_s, obs_loop_s = _time_observe(name, f, frames, grid, dt, quick)
    out[f"{name}_force_us"] = round(force_s * 1e6, 2)
    out[f"{name}_force_loop_us"] = round(loop_s * 1e6, 1)
    out[f"{name}_force_speedup"] = round(loop_s / force_s, 1)
    out[f"{name}_observe_ms"] = round(obs_s * 1e3, 3)
    out[f"{name}_observe_loop_ms"] = round(obs_loop_s * 1e3, 3)
    out[f"{name}_observe_speedup"] = round(obs_loop_s / obs_s, 2)
    out["_goal"] = force_s * 1e6 <= GOALS["force_us"] and obs_s * 1e3 <= GOALS["observe_ms"]
    return out


def run(quick: bool = False) -> dict:
    """Run the benchmark (see the module docstring); ``quick`` uses a 16^3 grid."""
    n = 16 if quick else 32
    grid = CGrid([-np.pi] * 3, [np.pi] * 3, (n, n, n))
    h = float(grid.cell_size[0])
    radius = 3 * h
    frames = [blob(grid, k * 0.2) for k in range(3)]
    dt = 0.05
    # q: a third of a cell outside the big ellipsoid's surface along +x, at the last frame.
    q = np.array([0.3 + 0.4 + 1.8 + h / 3, 0.2, -0.3])
    qdot = np.array([0.3, -0.1, 0.05])
    K_S, K = 0.05, 0.5
    out: dict = {
        "grid": list(grid.shape),
        "occupied_cells": int(frames[-1].sum()),
        "radius_rad": radius,
    }
    forces = {
        "static": StaticCForce(grid, K_S=K_S, radius=radius),
        "cog": COGCForce(grid, K_S=K_S, K=K, radius=radius),
        "md": MDCForce(grid, K_S=K_S, K=K, radius=radius),
        "pd": PDCForce(grid, K_S=K_S, K=K, radius=radius),
    }
    goals_met = True
    for name, f in forces.items():
        figures = _measure(name, f, frames, grid, dt, q, qdot, K_S, K, radius, quick)
        goals_met &= figures.pop("_goal")
        out.update(figures)
    out["goals_met"] = bool(goals_met)
    return out


def _kwargs(f) -> dict:
    """The keyword arguments that rebuild ``f`` on the same grid."""
    kw = {"K_S": f.K_S, "radius": f.radius}
    if hasattr(f, "K"):
        kw["K"] = f.K
    return kw
