"""Depth-map C-obstacle (Eq. 2) on the default scene, against a per-configuration Coal octree check.

Figures, all measured in the same run on the shipped ``default`` scene (the
softarm, a 160 x 120 camera, a box and a human arm in view, a 32^3 grid;
``quick`` uses an 8^3 grid):

* ``atlas_build_s``: building the manipulator depth atlas (no cache);
  ``atlas_bytes``, ``atlas_bytes_per_cell``, ``atlas_entries``.
* ``c_obstacle_ms``: median of :func:`cforce.cobstacle.depth_map.c_obstacle` over the
  whole grid (the lazy layouts built beforehand by
  :meth:`ManipulatorDepthAtlas.prepare`, once per atlas: ``atlas_prepare_s``).
* ``c_obstacle_wall_ms``: the same for a hard image, a flat wall at the arm's
  median far depth (``c_obstacle_wall_depth_m``) filling the frame: the cost
  grows with the (cell, pixel) pairs that satisfy Eq. 2.
* ``naive_ms``: :func:`cforce.testing.cobstacle.c_obstacle_naive` (one full-image
  comparison per cell) timed on ``naive_cells_timed`` random cells and
  **extrapolated** to the whole grid (``naive_ms_is_extrapolated``); checked
  equal to the fast result on those cells (``naive_agrees``).
* ``coal_octree_ms``: what a MoveIt-style user would do: back-project the depth
  image to points, ``coal.makeOctree(points, resolution)`` (resolution: the
  pixel footprint at the median observed depth), then for every cell Pinocchio
  ``computeCollisions`` of the arm against the octree (``stop_at_first``);
  ``coal_octree_build_ms`` separately. It sees surfaces only, not the grey
  areas, so it reports fewer cells (``coal_octree_occupied_fraction``).
* ``speedup_vs_coal_octree``, ``speedup_vs_naive``: ratios of the above.
* ``local_query_ms``: median :func:`local_cells` within ``local_query_radius_rad``
  of a free configuration next to the C-obstacle (its plan cached: the control
  loop's case, where ``q`` stays in a cell for many steps).
* ``depth_clearance_ms``: the minimum-distance estimate over the grid.
* ``agreement_with_exact``: fraction of the cells outside the two-pixel band
  (:mod:`cforce.cobstacle.validation`) on which Eq. 2 with ``eps = 0`` agrees with
  :func:`cforce.cobstacle.exact.exact_c_obstacle` (shadow volumes), with the band's
  fraction and the misses / false alarms outside it.
"""

from __future__ import annotations

import time

import coal
import numpy as np
import pinocchio as pin
from scipy import ndimage

from cforce.atlas.atlas import ManipulatorDepthAtlas
from cforce.benchmarks.kit import median_time
from cforce.cobstacle.depth_map import c_obstacle, depth_clearance
from cforce.cobstacle.exact import exact_c_obstacle
from cforce.cobstacle.local import local_cells
from cforce.cobstacle.validation import compare_with_exact
from cforce.grid import CGrid
from cforce.robot import load_robot
from cforce.scene.scene_file import load_scene
from cforce.testing.cobstacle import c_obstacle_naive

GOALS = {
    "c_obstacle_ms": 10.0,
    "speedup_vs_coal_octree": 20.0,
    "local_query_ms": 0.2,
    "atlas_build_s": 60.0,
}
"""The real-time goals: at most these (ms, s), and at least 20 for the speedup."""


def back_projected_points(cam, depth: np.ndarray) -> np.ndarray:
    """World points (m) of the valid pixels of a depth image, ``(N, 3)``."""
    seen = np.isfinite(depth) & (depth > 0)
    local = cam.rays()[seen] * depth[seen][:, None]
    return local @ np.asarray(cam.pose.rotation).T + np.asarray(cam.pose.translation)


def octree_c_obstacle(model, geometry, octree, grid: CGrid) -> np.ndarray:
    """Per cell, whether the arm collides with ``octree`` (Pinocchio + Coal); ``grid.shape``."""
    gm = geometry.copy()
    oid = gm.addGeometryObject(pin.GeometryObject("depth_octree", 0, pin.SE3.Identity(), octree))
    for i in range(oid):
        gm.addCollisionPair(pin.CollisionPair(i, oid))
    data = model.createData()
    gdata = pin.GeometryData(gm)
    centers = grid.centers
    out = np.fromiter(
        (
            pin.computeCollisions(model, data, gm, gdata, centers[k], True)
            for k in range(grid.n_cells)
        ),
        dtype=bool,
        count=grid.n_cells,
    )
    return out.reshape(grid.shape)


def _build(model, geometry, cam, grid: CGrid) -> tuple[ManipulatorDepthAtlas, dict]:
    """The atlas built without cache and prepared, with its build figures."""
    start = time.perf_counter()
    atlas = ManipulatorDepthAtlas.build(model, geometry, cam, grid, cache_dir=False)
    build_s = time.perf_counter() - start
    start = time.perf_counter()
    atlas.prepare()  # the lazy layouts, once per atlas
    prepare_s = time.perf_counter() - start
    return atlas, {
        "atlas_build_s": build_s,
        "atlas_bytes": atlas.nbytes,
        "atlas_bytes_per_cell": atlas.bytes_per_cell,
        "atlas_entries": atlas.n_entries,
        "atlas_depth_unit_m": atlas.unit,
        "atlas_prepare_s": prepare_s,
    }


def _time_wall(atlas: ManipulatorDepthAtlas, cam, eps: float) -> dict:
    """Eq. 2 on a hard image: a flat wall at the arm's median far depth fills the whole
    image, so about half of all (cell, pixel) pairs satisfy Eq. 2."""
    wall_depth = float(atlas.depth_of(np.median(atlas.layers[-1].far)))
    wall = np.full(cam.shape, wall_depth)
    wall_s = median_time(lambda: c_obstacle(atlas, wall, eps), repeat=7)
    return {"c_obstacle_wall_ms": 1e3 * wall_s, "c_obstacle_wall_depth_m": wall_depth}


def _time_naive(atlas, depth, eps: float, occupied, quick: bool) -> tuple[float, dict]:
    """The naive reference on random cells, extrapolated to the grid: ``(seconds, figures)``."""
    grid = atlas.grid
    rng = np.random.default_rng(0)
    n_naive = min(grid.n_cells, 64 if quick else 512)
    cells = rng.choice(grid.n_cells, n_naive, replace=False)
    start = time.perf_counter()
    naive = c_obstacle_naive(atlas, depth, eps, cells=cells)
    naive_s = (time.perf_counter() - start) / n_naive * grid.n_cells
    naive_agrees = bool(np.array_equal(naive, occupied.reshape(-1)[cells]))
    return naive_s, {
        "naive_ms": 1e3 * naive_s,
        "naive_ms_is_extrapolated": True,
        "naive_cells_timed": n_naive,
        "naive_agrees": naive_agrees,
    }


def _time_octree(model, geometry, cam, depth, grid: CGrid) -> tuple[float, dict]:
    """The Coal octree baseline (build, then every cell): ``(seconds, figures)``."""
    points = back_projected_points(cam, depth)
    resolution = float(cam.pixel_footprint(np.median(depth[np.isfinite(depth)])))
    start = time.perf_counter()
    octree = coal.makeOctree(np.ascontiguousarray(points), resolution)
    octree_build_s = time.perf_counter() - start
    start = time.perf_counter()
    octree_occ = octree_c_obstacle(model, geometry, octree, grid)
    octree_s = time.perf_counter() - start
    return octree_s, {
        "coal_octree_ms": 1e3 * octree_s,
        "coal_octree_build_ms": 1e3 * octree_build_s,
        "coal_octree_resolution_m": resolution,
        "coal_octree_points": int(len(points)),
        "coal_octree_occupied_fraction": float(octree_occ.mean()),
    }


def _time_local(atlas, depth, eps: float, occupied) -> dict:
    """The local query next to the C-obstacle, and the depth clearance over the grid."""
    grid = atlas.grid
    # a configuration a third of a cell off the centre of a free cell next to the C-obstacle
    ring = np.argwhere(ndimage.binary_dilation(occupied) & ~occupied)
    radius = 0.2
    q = grid.center(ring[len(ring) // 2]) if len(ring) else (grid.lower + grid.upper) / 2
    q = q + np.array([0.33, -0.33, 0.33]) * grid.cell_size
    local = local_cells(atlas, depth, q, radius, eps)
    local_s = median_time(lambda: local_cells(atlas, depth, q, radius, eps), repeat=51, number=50)
    clearance_s = median_time(lambda: depth_clearance(atlas, depth), repeat=5)
    return {
        "local_query_ms": 1e3 * local_s,
        "local_query_radius_rad": radius,
        "local_query_cells_checked": local.n_checked,
        "local_query_cells_occupied": int(len(local.indices)),
        "depth_clearance_ms": 1e3 * clearance_s,
    }


def _check_exact(model, geometry, scene, atlas, depth) -> dict:
    """Eq. 2 with ``eps = 0`` against Coal's exact C-obstacle (shadow volumes)."""
    cam = scene.camera
    start = time.perf_counter()
    exact_occ, distance = exact_c_obstacle(
        model,
        geometry,
        cam,
        scene.obstacles,
        atlas.grid,
        eps=0.0,
        shadow=True,
        return_distance=True,
        t=scene.time,
    )
    exact_s = time.perf_counter() - start
    agreement = compare_with_exact(atlas, cam, c_obstacle(atlas, depth, 0.0), distance)
    return {
        "exact_ms": 1e3 * exact_s,
        "agreement_with_exact": agreement.agreement_outside_band,
        "exact_band_fraction": agreement.band_fraction,
        "exact_misses_outside_band": agreement.misses_outside_band,
        "exact_false_alarms_outside_band": agreement.false_alarms_outside_band,
        "exact_occupied_fraction": agreement.exact_fraction,
    }


def goals_met(figures: dict) -> dict[str, bool]:
    """Which of :data:`GOALS` the figures meet."""
    return {
        "c_obstacle_ms<=10": figures["c_obstacle_ms"] <= GOALS["c_obstacle_ms"],
        "speedup_vs_coal_octree>=20": figures["speedup_vs_coal_octree"]
        >= GOALS["speedup_vs_coal_octree"],
        "local_query_ms<=0.2": figures["local_query_ms"] <= GOALS["local_query_ms"],
        "atlas_build_s<=60": figures["atlas_build_s"] <= GOALS["atlas_build_s"],
    }


def run(quick: bool = False) -> dict:
    """Run the benchmark; ``quick`` uses an 8^3 grid. Returns the figures (see module docstring)."""
    model, geometry = load_robot("softarm")
    scene = load_scene("default")
    cam = scene.camera
    shape = (8, 8, 8) if quick else scene.grid_shape
    grid = CGrid(model.lowerPositionLimit, model.upperPositionLimit, shape)
    depth = scene.render()
    eps = scene.eps

    atlas, atlas_figures = _build(model, geometry, cam, grid)
    occupied = c_obstacle(atlas, depth, eps)
    fast_s = median_time(lambda: c_obstacle(atlas, depth, eps), repeat=31)
    wall_figures = _time_wall(atlas, cam, eps)
    naive_s, naive_figures = _time_naive(atlas, depth, eps, occupied, quick)
    octree_s, octree_figures = _time_octree(model, geometry, cam, depth, grid)
    local_figures = _time_local(atlas, depth, eps, occupied)
    exact_figures = _check_exact(model, geometry, scene, atlas, depth)

    figures = {
        "scene": scene.name,
        "grid_shape": list(grid.shape),
        "n_cells": grid.n_cells,
        "image_shape": list(cam.shape),
        "pixels_seen": int(np.isfinite(depth).sum()),
        "eps_m": eps,
        "occupied_fraction": float(occupied.mean()),
        **atlas_figures,
        "c_obstacle_ms": 1e3 * fast_s,
        **wall_figures,
        **naive_figures,
        **octree_figures,
        "speedup_vs_coal_octree": octree_s / fast_s,
        "speedup_vs_naive": naive_s / fast_s,
        **local_figures,
        **exact_figures,
    }
    figures["goals_met"] = goals_met(figures)
    return figures
