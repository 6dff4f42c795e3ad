"""The atlas of a 6-dof arm at 8 cells a joint: build time, memory, query time, wrong cells.

The arm is UR5 from example-robot-data (the ``robots`` extra) with its six
joints free over their limits and an 8^6 grid (262,144 cells; ``quick``: 4^6),
seen by a 160 x 120 camera with a box and a ball in view. The wrist links,
whose layers would be rendered 8^4 to 8^6 times, are bounded by
:func:`cforce.geometry.bounding.bounding_geometry` (cylinders of revolution
about their joints, boxes); the base, shoulder, upper arm and forearm keep
their meshes. Figures:

* ``atlas_build_s`` (wall) and ``atlas_build_cpu_s`` (this process's CPU time,
  the work of one core on a shared machine: the goal is on it, <= 60 s);
* ``memory_after_prepare_mb``: the atlas's stored arrays
  (:attr:`ManipulatorDepthAtlas.nbytes`) plus what :meth:`~ManipulatorDepthAtlas.prepare`
  allocates (``tracemalloc``); ``memory_query_peak_mb``: the same plus the
  peak of one :func:`c_obstacle` and one :func:`local_cells` query. Goal <= 100 MB;
* ``c_obstacle_ms`` (whole grid) and ``local_query_ms`` (the cells within 1.5
  cell widths of a configuration next to the C-obstacle), CPU medians;
* the check against Coal's exact C-obstacle with the **real meshes**
  (:func:`exact_c_obstacle` on ``exact_cells`` random cells, ``cells=``; the full
  grid would take hours): misses and false alarms outside the two-pixel band
  (:mod:`cforce.cobstacle.validation`), goal 0, and inside it; the same against
  the bounding primitives (``bounds_...``: their signed distances measure deep
  penetrations, where the meshes' often stay within the band).

Without example-robot-data the benchmark reports ``skipped``.
"""

from __future__ import annotations

import time
import tracemalloc

import coal
import numpy as np
import pinocchio as pin
from scipy import ndimage

from cforce.atlas.atlas import ManipulatorDepthAtlas
from cforce.benchmarks.kit import median_cpu_time
from cforce.cobstacle.depth_map import c_obstacle
from cforce.cobstacle.exact import exact_c_obstacle
from cforce.cobstacle.local import local_cells
from cforce.cobstacle.validation import compare_with_exact
from cforce.errors import ModelError
from cforce.geometry.bounding import bounding_geometry
from cforce.geometry.camera import PinholeCamera
from cforce.geometry.render import render_depth
from cforce.grid import CGrid
from cforce.robot import example_robot_data, load_robot

GOALS = {"atlas_build_cpu_s": 60.0, "memory_query_peak_mb": 100.0, "wrong_cells_outside_band": 0}

OBSTACLES = [
    (coal.Box(0.2, 0.2, 0.3), pin.SE3(np.eye(3), np.array([0.5, 0.3, 0.15]))),
    (coal.Sphere(0.12), pin.SE3(np.eye(3), np.array([-0.3, 0.5, 0.7]))),
]


def ur5() -> tuple[pin.Model, pin.GeometryModel]:
    """UR5 of example-robot-data, its six joints free (raises ModelError without it)."""
    share = example_robot_data()
    urdf = share / "example-robot-data" / "robots" / "ur_description" / "urdf" / "ur5_robot.urdf"
    return load_robot(urdf, package_dirs=[share])


def camera() -> PinholeCamera:
    """The 160 x 120 camera of the benchmark, in front of the arm and to its left."""
    return PinholeCamera.look_at(
        [1.6, -1.8, 1.2], [0.0, 0.0, 0.35], width=160, height=120, fx=150.0, fy=150.0,
        cx=79.5, cy=59.5,
    )  # fmt: skip


def _build(model, geometry, cam, grid: CGrid) -> tuple[ManipulatorDepthAtlas, dict]:
    wall, cpu = time.perf_counter(), time.process_time()
    atlas = ManipulatorDepthAtlas.build(model, geometry, cam, grid, cache_dir=False)
    figures = {
        "atlas_build_s": time.perf_counter() - wall,
        "atlas_build_cpu_s": time.process_time() - cpu,
        "atlas_bytes": atlas.nbytes,
        "atlas_entries": atlas.n_entries,
        "atlas_layers": [list(layer.axes) for layer in atlas.layers],
    }
    return atlas, figures


def _query_point(atlas: ManipulatorDepthAtlas, occupied: np.ndarray) -> np.ndarray:
    """A configuration a third of a cell off the centre of a free cell next to the C-obstacle."""
    ring = np.argwhere(ndimage.binary_dilation(occupied) & ~occupied)
    grid = atlas.grid
    q = grid.center(ring[len(ring) // 2]) if len(ring) else (grid.lower + grid.upper) / 2
    return q + 0.33 * grid.cell_size * np.where(np.arange(grid.ndim) % 2, -1.0, 1.0)


def _memory_and_queries(
    atlas: ManipulatorDepthAtlas, depth: np.ndarray, quick: bool
) -> tuple[dict, np.ndarray]:
    """Memory after prepare and at the queries' peak (MB), and the queries' CPU medians."""
    tracemalloc.start()
    atlas.prepare()
    after_prepare = tracemalloc.get_traced_memory()[0]
    tracemalloc.reset_peak()
    occupied = c_obstacle(atlas, depth, 0.0)
    q = _query_point(atlas, occupied)
    radius = 1.5 * float(np.max(atlas.grid.cell_size))  # its cell and the next along each axis
    local = local_cells(atlas, depth, q, radius, 0.0)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    repeat = 3 if quick else 7
    stored = atlas.nbytes
    return {
        "memory_after_prepare_mb": (stored + after_prepare) / 1e6,
        "memory_query_peak_mb": (stored + peak) / 1e6,
        "occupied_fraction": float(occupied.mean()),
        "c_obstacle_ms": 1e3 * median_cpu_time(lambda: c_obstacle(atlas, depth, 0.0), repeat),
        "local_query_ms": 1e3
        * median_cpu_time(lambda: local_cells(atlas, depth, q, radius, 0.0), repeat, 20),
        "local_query_radius_rad": radius,
        "local_query_cells_checked": local.n_checked,
    }, occupied


def _check(model, geometry, cam, atlas, occupied, n_cells: int) -> dict:
    """Eq. 2 (``eps = 0``) against Coal's exact C-obstacle of the real meshes, on random cells."""
    rng = np.random.default_rng(0)
    cells = rng.choice(atlas.grid.n_cells, min(n_cells, atlas.grid.n_cells), replace=False)
    start = time.perf_counter()
    _, distance = exact_c_obstacle(
        model, geometry, cam, OBSTACLES, atlas.grid, return_distance=True, cells=cells
    )
    report = compare_with_exact(atlas, cam, occupied, distance, cells=cells)
    return {
        "exact_cells": int(cells.size),
        "exact_s": time.perf_counter() - start,
        "exact_fraction": report.exact_fraction,
        "band_fraction": report.band_fraction,
        "misses_outside_band": report.misses_outside_band,
        "false_alarms_outside_band": report.false_alarms_outside_band,
        "wrong_cells_outside_band": report.misses_outside_band + report.false_alarms_outside_band,
        "misses_in_band": report.misses_in_band,
        "false_alarms_in_band": report.false_alarms_in_band,
    }


def run(quick: bool = False) -> dict:
    """Run the benchmark; ``quick`` uses a 4^6 grid and fewer checked cells."""
    try:
        model, meshes = ur5()
    except ModelError as exc:
        return {"skipped": f"example-robot-data is not installed ({exc})"}
    cam = camera()
    grid = CGrid(model.lowerPositionLimit, model.upperPositionLimit, (4 if quick else 8,) * 6)
    bounded = bounding_geometry(model, meshes, grid.shape)
    depth = render_depth(cam, OBSTACLES)
    atlas, figures = _build(model, bounded, cam, grid)
    query, occupied = _memory_and_queries(atlas, depth, quick)
    figures = {
        "robot": "ur5",
        "grid_shape": list(grid.shape),
        "n_cells": grid.n_cells,
        "image_shape": [cam.height, cam.width],
        "geometry": {g.name: type(g.geometry).__name__ for g in bounded.geometryObjects},
        **figures,
        **query,
        **_check(model, meshes, cam, atlas, occupied, 60 if quick else 300),
    }
    bounds = _check(model, bounded, cam, atlas, occupied, 60 if quick else 300)
    figures.update({f"bounds_{key}": value for key, value in bounds.items()})
    figures["goals_met"] = {
        "atlas_build_cpu_s<=60": figures["atlas_build_cpu_s"] <= GOALS["atlas_build_cpu_s"],
        "memory_query_peak_mb<=100": figures["memory_query_peak_mb"]
        <= GOALS["memory_query_peak_mb"],
        "wrong_cells_outside_band==0": figures["wrong_cells_outside_band"] == 0
        and figures["bounds_wrong_cells_outside_band"] == 0,
    }
    figures["meets_goal"] = all(figures["goals_met"].values())
    return figures
