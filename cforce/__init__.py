"""Active compliance from depth images: the depth-map C-obstacle and repulsive C-forces.

Implements Sections II and III of Schiavi, Flacco and Bicchi, "Integration of
Active and Passive Compliance Control for Safe Human-Robot Coexistence"
(ICRA 2009). Works for any robot given as a Pinocchio ``Model`` and
``GeometryModel``.
"""

from cforce.camera import PinholeCamera
from cforce.ellipse2d import EllipseObstacle
from cforce.exact import exact_c_obstacle
from cforce.errors import CacheError, CForceError, InvalidInputError, ModelError
from cforce.forces import CForce, COGCForce, InverseDistance, MDCForce, PDCForce, StaticCForce
from cforce.grid import CGrid
from cforce.human import HumanArm
from cforce.raycast import ray_intervals
from cforce.render import render_depth
from cforce.scene import Scene, load_scene
from cforce.sensor import DepthSensor
from cforce.sim2d import Scenario, SimResult, load_scenario, simulate
from cforce.sim2d_sweep import SweepResult, speed_threshold_sweep

__all__ = [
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
    "MDCForce",
    "ModelError",
    "PDCForce",
    "PinholeCamera",
    "Scenario",
    "Scene",
    "SimResult",
    "StaticCForce",
    "SweepResult",
    "exact_c_obstacle",
    "load_scenario",
    "load_scene",
    "ray_intervals",
    "render_depth",
    "simulate",
    "speed_threshold_sweep",
]
