"""Depth-space clearance of a 7-joint arm: time per 160 x 120 frame against the brute force.

The arm is Panda from example-robot-data (its 7 arm joints; the shipped 3-joint
arm when the ``robots`` extra is not installed), 16 control points along its
links (:func:`cforce.cobstacle.depth_space.control_points_along`), a 160 x 120
camera and two frames: a box and a pole in the workspace (sparse), and the same
with a wall behind the arm filling much of the image (dense). Per frame it
times the clearance (image preparation, forward kinematics, windowed search)
and the repulsive torques (plus the Jacobians), against the brute force of
:mod:`cforce.testing.depth_space` (every control point against every observed
pixel, no window) on the same frame, and reports the largest difference
between the two (m; round-off only). Times are medians of the process's CPU
time (:func:`cforce.benchmarks.kit.median_cpu_time`: the work of one core,
without the waits of a shared machine); the goal is at most 5 ms per frame.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from cforce.benchmarks.kit import median_cpu_time
from cforce.cobstacle.depth_space import DepthSpaceClearance, control_points_along
from cforce.errors import ModelError
from cforce.geometry.camera import PinholeCamera
from cforce.geometry.render import render_depth
from cforce.robot import example_robot_data, load_robot
from cforce.testing.depth_space import depth_space_distances_brute_force

PANDA_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]


def _arm() -> tuple[str, pin.Model]:
    """Panda's 7 arm joints, or the shipped arm without example-robot-data."""
    try:
        share = example_robot_data()
    except ModelError:
        return "softarm", load_robot("softarm")[0]
    urdf = share / "example-robot-data" / "robots" / "panda_description" / "urdf" / "panda.urdf"
    return "panda", load_robot(urdf, package_dirs=[share], free_joints=PANDA_JOINTS)[0]


def _frames(cam: PinholeCamera) -> dict[str, np.ndarray]:
    box = (coal.Box(0.2, 0.3, 0.4), pin.SE3(np.eye(3), np.array([0.45, 0.25, 0.25])))
    pole = (
        coal.Capsule(0.05, 0.4),
        pin.SE3(pin.utils.rpyToMatrix(1.0, 0.3, 0.0), np.array([0.3, -0.3, 0.6])),
    )
    wall = (coal.Box(0.05, 3.0, 2.0), pin.SE3(np.eye(3), np.array([-0.6, 0.0, 0.8])))
    return {
        "sparse": render_depth(cam, [box, pole]),
        "dense": render_depth(cam, [box, pole, wall]),
    }


def run(quick: bool = False) -> dict:
    """Run the benchmark; ``quick`` times fewer repetitions. Returns the figures."""
    name, model = _arm()
    cam = PinholeCamera.look_at(
        [1.8, -1.2, 1.3], [0.3, 0.0, 0.4], width=160, height=120, fx=150.0, fy=150.0,
        cx=79.5, cy=59.5,
    )  # fmt: skip
    clearance = DepthSpaceClearance(model, cam, control_points_along(model, 16, (0, 0, 0.1)))
    rng = np.random.default_rng(0)
    q = pin.neutral(model) + rng.uniform(-0.5, 0.5, model.nq)
    repeat, number = (5, 2) if quick else (21, 10)
    out: dict = {"arm": name, "dof": model.nv, "control_points": 16, "image": [160, 120]}
    for label, depth in _frames(cam).items():
        c = clearance.clearance(depth, q)
        ref, _ = depth_space_distances_brute_force(cam, depth, c.points, clearance.rho)
        seen = np.isfinite(ref)
        fast_s = median_cpu_time(
            lambda d=depth: clearance.clearance(d, q), repeat=repeat, number=number
        )
        torque_s = median_cpu_time(
            lambda d=depth: clearance.torques(d, q), repeat=repeat, number=number
        )
        points = c.points
        brute_s = median_cpu_time(
            lambda d=depth, p=points: depth_space_distances_brute_force(cam, d, p, clearance.rho),
            repeat=repeat,
            number=number,
        )
        out[label] = {
            "obstacle_pixels": int(np.isfinite(depth).sum()),
            "min_clearance_m": c.minimum,
            "max_difference_from_brute_force_m": float(
                np.max(np.abs(c.distance[seen] - ref[seen]), initial=0.0)
            ),
            "same_points_within_rho": bool(np.array_equal(seen, np.isfinite(c.distance))),
            "clearance_ms": 1e3 * fast_s,
            "torques_ms": 1e3 * torque_s,
            "brute_force_ms": 1e3 * brute_s,
            "brute_force_over_clearance_time": brute_s / fast_s,
        }
    return out
