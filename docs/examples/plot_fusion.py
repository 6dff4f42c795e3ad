"""
Two cameras, grey areas and the self-filter
===========================================

A single camera cannot see behind the box and the person's arm: the space they
hide (the grey area of the paper's Fig. 2) counts as obstacle, so the
C-obstacle of Eq. 2 holds cells where the arm touches nothing. The paper's
future work (Section VII) proposes several depth sensors; a cell that any
camera proves free is free, so the fused C-obstacle is the AND of the
cameras' C-obstacles. The grey-area cells are those of the C-obstacle where
the arm does not touch an obstacle (Coal's exact C-obstacle of the bare
obstacles).

Last, the camera also sees the arm itself: left in the image, the arm's own
pixels put its current configuration in the C-obstacle. The self-filter
removes them.
"""

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pinocchio as pin

from cforce import (
    CGrid,
    ManipulatorDepthAtlas,
    c_obstacle,
    exact_c_obstacle,
    fused_c_obstacle,
    load_robot,
    load_scene,
    render_depth,
    self_filter,
)
from cforce.cobstacle import grey_area_reduction

quick = bool(os.environ.get("SAFE_COEXISTENCE_QUICK"))
model, geometry = load_robot("softarm")
scene = load_scene("two_cameras")
n = 8 if quick else 16
grid = CGrid(model.lowerPositionLimit, model.upperPositionLimit, (n, n, n))

# %%
# One atlas per camera on the same grid (``cache_dir=False``: built here, not
# cached; the default caches it under ``~/.cache/safe-coexistence``).
views = []
for k, cam in enumerate(scene.cameras):
    atlas = ManipulatorDepthAtlas.build(model, geometry, cam, grid, cache_dir=False)
    views.append((atlas, scene.render(camera=k)))
    print(f"camera {k}: {atlas.n_entries} (cell, pixel) entries, built in {atlas.build_time_s:.1f} s")

# %%
# Grey-area cells of each camera alone and of the fused C-obstacle.
touching = exact_c_obstacle(model, geometry, scene.camera, scene.obstacles, grid, shadow=False, t=scene.time)
report = grey_area_reduction(views, touching, eps=0.0)
for key, value in report.items():
    print(f"{key}: {value}")

occupied = [c_obstacle(atlas, depth, eps=0.0) for atlas, depth in views]
fused = fused_c_obstacle(views, eps=0.0)
assert not np.any(fused & ~occupied[0]), "fusion only removes cells"

fig, axes = plt.subplots(1, 4, figsize=(13, 3.4))
for ax, (_, depth), title in zip(axes[:2], views, ("camera 0", "camera 1"), strict=True):
    ax.imshow(np.where(np.isfinite(depth), depth, np.nan), cmap="viridis_r")
    ax.set_title(f"{title}: depth (m)")
    ax.set_axis_off()
k = int(np.argmax(occupied[0].sum(axis=(0, 1))))
extent = (grid.lower[0], grid.upper[0], grid.lower[1], grid.upper[1])
for ax, occ, title in zip(axes[2:], (occupied[0], fused), ("camera 0 alone", "both cameras"), strict=True):
    shade = occ[:, :, k].astype(float) + touching[:, :, k]
    ax.imshow(shade.T, origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=2, aspect="auto")
    ax.set_title(f"{title}: {int(occ.sum())} cells")
    ax.set_xlabel("base yaw (rad)")
axes[2].set_ylabel("shoulder pitch (rad)")
fig.suptitle(f"C-obstacle at elbow = {grid.axes[2][k]:+.2f} rad (black: touching, grey: grey area)")
fig.tight_layout()
fig.savefig("fusion.png", dpi=100)

# %%
# The self-filter. Render the arm at ``q`` together with the obstacles, as the
# camera would see it; Eq. 2 then puts ``q`` itself in the C-obstacle. With the
# arm's pixels removed at the measured configuration it does not.
atlas0, clean = views[0]
cam = scene.camera
q = np.array([0.6, 0.2, 0.5])
data, gdata = model.createData(), geometry.createData()
pin.forwardKinematics(model, data, q)
pin.updateGeometryPlacements(model, data, geometry, gdata)
arm_shapes = [(obj.geometry, gdata.oMg[i]) for i, obj in enumerate(geometry.geometryObjects)]
seen = render_depth(cam, list(scene.primitives()) + arm_shapes)
filtered = self_filter(atlas0, seen, q, margin=0.01)
cell = grid.index_of(q)
for name, image in (("with the arm", seen), ("self-filtered", filtered), ("obstacles only", clean)):
    occ = c_obstacle(atlas0, image, eps=scene.eps)
    print(f"{name:15s}: {int(occ.sum()):5d} cells, cell of q occupied: {bool(occ[tuple(cell)])}")

fig, axes = plt.subplots(1, 2, figsize=(8, 3.2))
for ax, image, title in zip(axes, (seen, filtered), ("seen (arm included)", "self-filtered"), strict=True):
    ax.imshow(np.where(np.isfinite(image), image, np.nan), cmap="viridis_r")
    ax.set_title(title)
    ax.set_axis_off()
fig.tight_layout()
fig.savefig("self_filter.png", dpi=100)
