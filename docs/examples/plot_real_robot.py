"""
A robot of your own: UR5 with its meshes, three joints and the whole arm
========================================================================

The C-obstacle works for any Pinocchio model. This example loads UR5 from
example-robot-data (``pip install "safe-coexistence[robots]"``) with its real
collision meshes, builds the manipulator depth atlas and the C-obstacle of
Eq. 2 over its first three joints (the wrist locked), then gives all six
joints a depth-space clearance (after Flacco et al., ICRA 2012) and lets its
repulsive torques push the arm away from a ball that moves across its path.

The arm swings its shoulder towards a goal while the ball comes at it; the
camera looks down, so the space the ball hides (which counts as obstacle) lies
under it. Without repulsion the arm passes a few centimetres from the ball;
with it, the arm holds back. The loop is kinematic and plain (attraction to the
goal plus the torques ``J^T f`` used as joint velocities): a demonstration of
the interface, not a tuned avoidance controller.
"""

import os

import coal
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pinocchio as pin

from cforce import (
    CGrid,
    DepthSpaceClearance,
    ManipulatorDepthAtlas,
    PinholeCamera,
    c_obstacle,
    load_robot,
    render_depth,
)
from cforce.cobstacle import control_points_along
from cforce.robot import example_robot_data

quick = bool(os.environ.get("SAFE_COEXISTENCE_QUICK"))
share = example_robot_data()
urdf = share / "example-robot-data" / "robots" / "ur_description" / "urdf" / "ur5_robot.urdf"
arm3 = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"]
model3, geometry3 = load_robot(urdf, package_dirs=[share], free_joints=arm3)
model, geometry = load_robot(urdf, package_dirs=[share])
cam = PinholeCamera.look_at(  # 2.3 m above the workspace, looking down
    [0.3, -0.2, 2.6], [0.3, 0.0, 0.3], up=(0.0, 1.0, 0.0),
    width=160, height=120, fx=150.0, fy=150.0, cx=79.5, cy=59.5,
)  # fmt: skip


def ball(t: float) -> list:
    """A ball of 0.1 m radius coming at the arm at 0.3 m/s, at the height of its forearm."""
    return [(coal.Sphere(0.1), pin.SE3(np.eye(3), np.array([1.2 - 0.3 * t, 0.1, 0.35])))]


# %%
# The C-obstacle of the first three joints: the meshes are rasterised into
# depth maps, every pixel a triangle touches counts, at its farthest depth.
n = 6 if quick else 12
grid = CGrid(model3.lowerPositionLimit, model3.upperPositionLimit, (n, n, n))
atlas = ManipulatorDepthAtlas.build(model3, geometry3, cam, grid, cache_dir=False)
occupied = c_obstacle(atlas, render_depth(cam, ball(2.0)), eps=0.02)
print(f"atlas: {atlas.n_entries} entries in {atlas.build_time_s:.1f} s; "
      f"C-obstacle: {occupied.mean():.1%} of {grid.n_cells} cells")

# %%
# The whole arm: 16 control points along the links, their clearance to the
# depth image, and repulsive torques; a joint-space attraction to the goal plus
# the repulsion, integrated as velocities (a kinematic arm).
points = control_points_along(model, 16, tip=(0.0, 0.1, 0.0))
clearance = DepthSpaceClearance(model, cam, points, rho=0.4)
q_start = np.array([-0.6, -1.2, 1.4, -1.6, -1.57, 0.0])
q_goal = np.array([0.9, -1.2, 1.4, -1.6, -1.57, 0.0])
dt, steps = 0.1, (30 if quick else 60)


def run(react: bool) -> tuple[np.ndarray, np.ndarray]:
    q, times, lowest = q_start.copy(), [], []
    for k in range(steps):
        t = k * dt
        depth = render_depth(cam, ball(t))
        tau, c = clearance.torques(depth, q, F_max=60.0, alpha=6.0)
        qdot = 0.5 * (q_goal - q) + (1.0 * tau if react else 0.0)
        q = q + dt * np.clip(qdot, -1.5, 1.5)
        times.append(t)
        lowest.append(c.minimum if np.isfinite(c.minimum) else clearance.rho)
    return np.array(times), np.array(lowest)


t, with_repulsion = run(True)
_, without = run(False)
print(f"smallest clearance: {with_repulsion.min():.3f} m with repulsion, "
      f"{without.min():.3f} m without")

fig, ax = plt.subplots(figsize=(6, 3.5))
ax.plot(t, without, label="no repulsion")
ax.plot(t, with_repulsion, label="depth-space repulsion")
ax.set_xlabel("time (s)")
ax.set_ylabel("arm clearance (m, up to rho)")
ax.legend()
fig.tight_layout()
fig.savefig("real_robot_clearance.png")
