"""Two depth cameras fused: grey-area (occluded) cells removed on the two_cameras scene.

On the shipped ``two_cameras`` scene (the default scene seen by a second
camera from the other side; 32^3 grid, ``quick``: 8^3) this reports, with
``eps = 0``: the C-obstacle and grey-area cells of each camera alone and of
the fused C-obstacle (:func:`cforce.cobstacle.fusion.grey_area_reduction`; grey = in the
C-obstacle but not touching an obstacle, from ``exact_c_obstacle(shadow=False)``),
the share of the first camera's grey area that the second removes, the
touching cells lost by fusion (only where contact is thinner than the pixel
gap), and the time of the fused C-obstacle against one camera's. Atlases come
from the disk cache when present.
"""

from __future__ import annotations

import numpy as np

from cforce.atlas.atlas import ManipulatorDepthAtlas
from cforce.benchmarks.kit import median_time
from cforce.cobstacle.depth_map import c_obstacle
from cforce.cobstacle.exact import exact_c_obstacle
from cforce.cobstacle.fusion import fused_c_obstacle, grey_area_reduction
from cforce.grid import CGrid
from cforce.robot import load_robot
from cforce.scene.scene_file import load_scene


def run(quick: bool = False) -> dict:
    """Run the benchmark; ``quick`` uses an 8^3 grid. Returns the figures (module docstring)."""
    model, geometry = load_robot("softarm")
    scene = load_scene("two_cameras")
    shape = (8, 8, 8) if quick else scene.grid_shape
    grid = CGrid(model.lowerPositionLimit, model.upperPositionLimit, shape)
    views = []
    for cam in scene.cameras:
        atlas = ManipulatorDepthAtlas.build(model, geometry, cam, grid)
        views.append((atlas, scene.render(camera=len(views))))
    touching = exact_c_obstacle(
        model, geometry, scene.cameras[0], scene.obstacles, grid, shadow=False, t=scene.time
    )
    report = grey_area_reduction(views, touching, eps=0.0)
    for atlas, _ in views:
        atlas.prepare()  # the lazy layouts, before timing
    single_s = median_time(lambda: c_obstacle(*views[0], 0.0), repeat=21)
    fused_s = median_time(lambda: fused_c_obstacle(views, 0.0), repeat=21)
    exact_shadow = exact_c_obstacle(
        model, geometry, scene.cameras[0], scene.obstacles, grid, shadow=True, t=scene.time
    )
    return {
        "scene": scene.name,
        "grid_shape": list(grid.shape),
        "cameras": len(scene.cameras),
        **report,
        "exact_shadow_cells_camera0": int(np.sum(exact_shadow)),
        "single_c_obstacle_ms": 1e3 * single_s,
        "fused_c_obstacle_ms": 1e3 * fused_s,
        "fused_over_single_time": fused_s / single_s,
    }
