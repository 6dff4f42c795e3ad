"""
The depth-map C-obstacle
========================

The camera of the default scene sees a box and a person's arm. The
manipulator depth atlas holds the arm's far-side depth on every pixel for
every cell of a C-space grid; Eq. 2 of the paper (``M_dm(q) >= O_dm - eps`` on
some pixel) then gives the C-obstacle of the whole grid in a fraction of a
millisecond. The result is checked cell by cell against Coal's exact signed
distances to the obstacles' shadow volumes.
"""

import os

import numpy as np
from matplotlib.figure import Figure

from cforce import (
    CGrid,
    ManipulatorDepthAtlas,
    c_obstacle,
    depth_clearance,
    exact_c_obstacle,
    load_robot,
    load_scene,
    local_cells,
)
from cforce.cobstacle import compare_with_exact

quick = bool(os.environ.get("SAFE_COEXISTENCE_QUICK"))
model, geometry = load_robot("softarm")
scene = load_scene("default")
cam = scene.camera
n = 8 if quick else 20
grid = CGrid(model.lowerPositionLimit, model.upperPositionLimit, (n, n, n))
atlas = ManipulatorDepthAtlas.build(model, geometry, cam, grid, cache_dir=False)
print(atlas)
print(f"{atlas.bytes_per_cell:.0f} bytes per cell, depth quantum {atlas.unit * 1e3:.1f} mm")

# %%
# The observed depth and Eq. 2 over the grid, with the scene's safety margin.
depth = scene.render()
occupied = c_obstacle(atlas, depth, eps=scene.eps)
clearance = depth_clearance(atlas, depth)
print(f"{occupied.sum()} of {grid.n_cells} cells in the C-obstacle")
print(f"smallest clearance estimate: {clearance.min():.3f} m")

# %%
# What the control loop asks: the C-obstacle cells within 0.4 rad of the arm.
q = np.array([-0.3, 0.3, 0.4])
near = local_cells(atlas, depth, q, radius=0.4, eps=scene.eps)
print(f"{len(near.indices)} occupied of {near.n_checked} cells within 0.4 rad of q = {q}")

# %%
# Check against Coal: outside a band of two pixel footprints the two agree.
_, distance = exact_c_obstacle(
    model,
    geometry,
    cam,
    scene.obstacles,
    grid,
    eps=0.0,
    shadow=True,
    return_distance=True,
    t=scene.time,
)
report = compare_with_exact(atlas, cam, c_obstacle(atlas, depth, 0.0), distance)
print(report)

fig = Figure(figsize=(9, 3.6))
ax0, ax1 = fig.subplots(1, 2)
ax0.imshow(np.where(np.isfinite(depth), depth, np.nan), cmap="viridis_r")
ax0.set_title("observed depth (m)")
k = int(np.argmax(occupied.sum(axis=(0, 1))))
extent = (grid.lower[0], grid.upper[0], grid.lower[1], grid.upper[1])
ax1.imshow(occupied[:, :, k].T, origin="lower", extent=extent, cmap="Greys", aspect="auto")
ax1.set_xlabel("base yaw (rad)")
ax1.set_ylabel("shoulder pitch (rad)")
ax1.set_title(f"C-obstacle at elbow = {grid.axes[2][k]:+.2f} rad")
fig.tight_layout()
fig.savefig("cobstacle.png", dpi=100)
