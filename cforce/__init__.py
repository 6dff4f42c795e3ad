"""Active compliance from depth images: the depth-map C-obstacle and repulsive C-forces.

Implements Sections II and III of Schiavi, Flacco and Bicchi, "Integration of
Active and Passive Compliance Control for Safe Human-Robot Coexistence"
(ICRA 2009). Works for any robot given as a Pinocchio ``Model`` and
``GeometryModel``.
"""

from cforce.geometry.armdepth import ArmDepth
from cforce.atlas.atlas import ManipulatorDepthAtlas
from cforce.geometry.camera import PinholeCamera
from cforce.cobstacle.depth_map import c_obstacle, c_obstacle_naive, depth_clearance
from cforce.sim2d.ellipse import EllipseObstacle
from cforce.cobstacle.exact import exact_c_obstacle
from cforce.errors import CacheError, CForceError, InvalidInputError, ModelError
from cforce.forces import CForce, COGCForce, InverseDistance, MDCForce, PDCForce, StaticCForce
from cforce.cobstacle.fusion import fused_c_obstacle, grey_area_reduction
from cforce.grid import CGrid
from cforce.scene.human import HumanArm
from cforce.cobstacle.local import LocalCells, local_cells
from cforce.geometry.raycast import ray_intervals
from cforce.geometry.render import render_depth
from cforce.robot import load_robot
from cforce.scene.scene_file import Scene, load_scene
from cforce.scene.self_filter import self_filter
from cforce.scene.sensor import DepthSensor
from cforce.sim2d.simulate import Scenario, SimResult, load_scenario, simulate
from cforce.sim2d.sweep import SweepResult, speed_threshold_sweep
from cforce.cobstacle.validation import compare_with_exact

__all__ = [
    "ArmDepth",
    "CForce",
    "CForceError",
    "CGrid",
    "COGCForce",
    "CacheError",
    "DepthSensor",
    "EllipseObstacle",
    "HumanArm",
    "InvalidInputError",
    "InverseDistance",
    "LocalCells",
    "MDCForce",
    "ManipulatorDepthAtlas",
    "ModelError",
    "PDCForce",
    "PinholeCamera",
    "Scenario",
    "Scene",
    "SimResult",
    "StaticCForce",
    "SweepResult",
    "c_obstacle",
    "c_obstacle_naive",
    "compare_with_exact",
    "depth_clearance",
    "exact_c_obstacle",
    "fused_c_obstacle",
    "grey_area_reduction",
    "load_robot",
    "load_scenario",
    "load_scene",
    "local_cells",
    "ray_intervals",
    "render_depth",
    "self_filter",
    "simulate",
    "speed_threshold_sweep",
]
