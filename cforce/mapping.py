"""A scene's depth image(s) and C-obstacle, written to files with pictures and a summary.

The work behind ``cforce map`` and the C-obstacle part of
``safe-brachistochrone reproduce``: render each camera of a scene, optionally
pass the image through the depth-sensor model, build (or load the cached)
manipulator depth atlas, evaluate Eq. 2 (fused over cameras when several are
asked for), and optionally compare with Coal's exact C-obstacle.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from cforce.atlas.atlas import ManipulatorDepthAtlas
from cforce.cobstacle.depth_map import c_obstacle, check_eps, depth_clearance
from cforce.cobstacle.exact import exact_c_obstacle
from cforce.cobstacle.fusion import fused_c_obstacle
from cforce.cobstacle.validation import compare_with_exact
from cforce.errors import InvalidInputError
from cforce.geometry.camera import PinholeCamera
from cforce.grid import CGrid
from cforce.plotting.cobstacle import plot_c_obstacle_3d, plot_c_obstacle_slices, plot_depth
from cforce.scene.scene_file import Scene
from cforce.scene.sensor import DepthSensor

View = tuple[ManipulatorDepthAtlas, np.ndarray, PinholeCamera]
"""One camera's atlas, its depth image (m) and the camera."""


def map_scene(
    scene: Scene,
    model: pin.Model,
    geometry: pin.GeometryModel,
    out: str | Path,
    *,
    eps: float | None = None,
    t: float | None = None,
    grid_shape: Sequence[int] | None = None,
    cameras: Sequence[int] = (0,),
    invalid: str = "occupied",
    sensor: bool = False,
    seed: int = 0,
    agreement: bool = False,
    cache_dir: str | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Map ``scene`` for the robot ``(model, geometry)``; write files in ``out``; return a summary.

    Args:
        eps: safety margin of Eq. 2, m (default: the scene's).
        t: instant to pose moving obstacles, s (default: the scene's).
        grid_shape: cells per joint over the scene's grid box (default: the scene's).
        cameras: which of the scene's cameras; several are fused (a cell is
            free when any camera proves it free).
        invalid: policy for NaN/0 pixels, ``"occupied"`` or ``"free"``.
        sensor: pass each image through the scene's sensor model (or a typical
            ToF sensor when the scene has none), seeded by ``seed + camera``.
        agreement: also compare with :func:`cforce.cobstacle.exact.exact_c_obstacle`
            (``eps = 0``), adding ``agreement`` to the summary.

    Writes ``depth.npz``/``depth.png`` (``depth_K.*`` per camera when several),
    ``c_obstacle.npz`` and, for a 3-D C-space, ``c_obstacle_3d.png`` and
    ``c_obstacle_slices.png``. The summary lists them under ``written``.
    """
    eps = check_eps(scene.eps if eps is None else eps)
    t = scene.time if t is None else float(t)
    grid = _grid(scene, model, grid_shape)
    cams = _cameras(scene, cameras)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    views, written = [], []
    for k in cams:
        atlas = ManipulatorDepthAtlas.build(
            model, geometry, scene.cameras[k], grid, progress=progress, cache_dir=cache_dir
        )
        depth = _depth(scene, k, t, sensor, seed)
        written += _write_depth(scene, k, t, depth, out, several=len(cams) > 1)
        views.append((atlas, depth, scene.cameras[k]))
    occupied, files = _write_c_obstacle(scene, model, grid, views, cams, eps, invalid, out)
    written += files
    summary = _summary(scene, cams, t, eps, invalid, grid, occupied, views, sensor, written)
    if agreement:
        reports = [_agreement(model, geometry, scene, grid, view, invalid, t) for view in views]
        summary["agreement"] = reports if len(reports) > 1 else reports[0]
    return summary


def _grid(scene: Scene, model: pin.Model, grid_shape: Sequence[int] | None) -> CGrid:
    """The scene's C-space grid, re-celled to ``grid_shape`` when given."""
    grid = scene.grid(model)
    if grid_shape is None:
        return grid
    if len(grid_shape) != model.nv:
        raise InvalidInputError(
            f"grid_shape takes {model.nv} numbers (one per joint), got {list(grid_shape)}"
        )
    return CGrid(grid.lower, grid.upper, grid_shape)


def _cameras(scene: Scene, cameras: Sequence[int]) -> list[int]:
    """The camera numbers asked for, checked against the scene's cameras."""
    cams = list(cameras)
    bad = [k for k in cams if not 0 <= k < len(scene.cameras)]
    if bad or not cams:
        raise InvalidInputError(
            f"cameras {cams}: the scene has {len(scene.cameras)} camera(s), numbered from 0"
        )
    return cams


def _depth(scene: Scene, k: int, t: float, sensor: bool, seed: int) -> np.ndarray:
    """Camera ``k``'s depth image (m) at ``t`` (s), through the sensor model if asked."""
    depth = scene.render(camera=k, t=t)
    if sensor:
        model_k = scene.sensor or DepthSensor.typical_tof()
        model_k.reset(seed + k)
        depth = model_k.measure(depth)
    return depth


def _write_depth(
    scene: Scene, k: int, t: float, depth: np.ndarray, out: Path, several: bool
) -> list[Path]:
    """Write camera ``k``'s depth image as ``.npz`` (with the camera) and ``.png``."""
    cam = scene.cameras[k]
    stem = f"depth_{k}" if several else "depth"
    np.savez(
        out / f"{stem}.npz",
        depth=depth,
        intrinsics=np.array([cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy]),
        world_T_camera=cam.pose.homogeneous,
    )
    plot_depth(depth, out / f"{stem}.png", title=f"{scene.name}: camera {k}, t = {t:g} s")
    return [out / f"{stem}.npz", out / f"{stem}.png"]


def _write_c_obstacle(
    scene: Scene,
    model: pin.Model,
    grid: CGrid,
    views: list[View],
    cams: list[int],
    eps: float,
    invalid: str,
    out: Path,
) -> tuple[np.ndarray, list[Path]]:
    """Eq. 2 over the views (fused when several); write ``c_obstacle.npz`` and its pictures."""
    pairs = [(a, d) for a, d, _ in views]
    occupied = (
        fused_c_obstacle(pairs, eps, invalid)
        if len(views) > 1
        else c_obstacle(*pairs[0], eps, invalid)
    )
    names = list(model.names)[1:]
    arrays = {
        "occupied": occupied,
        "grid_lower": grid.lower,
        "grid_upper": grid.upper,
        "grid_shape": np.array(grid.shape),
        "eps": np.array(eps),
        "joint_names": np.array(names),
        "cameras": np.array(cams),
    }
    if len(views) == 1:
        arrays["clearance"] = depth_clearance(*pairs[0], invalid)
    np.savez(out / "c_obstacle.npz", **arrays)
    written = [out / "c_obstacle.npz"]
    label = f"{scene.name}, eps = {eps:g} m" + (", fused" if len(views) > 1 else "")
    if grid.ndim == 3:
        title = f"C-obstacle ({label})"
        written.append(
            plot_c_obstacle_3d(occupied, grid, out / "c_obstacle_3d.png", names, title=title)
        )
        written.append(
            plot_c_obstacle_slices(
                occupied, grid, out / "c_obstacle_slices.png", names, title=title
            )
        )
    return occupied, written


def _summary(
    scene: Scene,
    cams: list[int],
    t: float,
    eps: float,
    invalid: str,
    grid: CGrid,
    occupied: np.ndarray,
    views: list[View],
    sensor: bool,
    written: list[Path],
) -> dict[str, Any]:
    """The JSON-ready summary of :func:`map_scene` (before the agreement)."""
    return {
        "scene": scene.name,
        "cameras": cams,
        "time_s": t,
        "eps_m": eps,
        "invalid": invalid,
        "grid_shape": list(grid.shape),
        "n_cells": grid.n_cells,
        "occupied_cells": int(occupied.sum()),
        "occupied_fraction": float(occupied.mean()),
        "pixels_seen": [int(np.isfinite(d).sum()) for _, d, _ in views],
        "pixels_invalid": [int((np.isnan(d) | (d == 0)).sum()) for _, d, _ in views],
        "sensor": bool(sensor),
        "atlas_bytes": [a.nbytes for a, _, _ in views],
        "atlas_build_s": [a.build_time_s for a, _, _ in views],
        "written": [str(p) for p in written],
    }


def _agreement(
    model: pin.Model,
    geometry: pin.GeometryModel,
    scene: Scene,
    grid: CGrid,
    view: View,
    invalid: str,
    t: float,
) -> dict[str, Any]:
    """One view's Eq. 2 at ``eps = 0`` against Coal's exact C-obstacle, as a dictionary."""
    atlas, depth, cam = view
    _, distance = exact_c_obstacle(
        model, geometry, cam, scene.obstacles, grid,
        eps=0.0, shadow=True, return_distance=True, t=t,
    )  # fmt: skip
    occupied_0 = c_obstacle(atlas, depth, 0.0, invalid)
    return compare_with_exact(atlas, cam, occupied_0, distance).as_dict()
